// Where playback is: a frame index, playing or not, looping over one take's frames. Pure (no DOM,
// no clock of its own): the viewer's clock calls `advance`, the UI reads snapshots through
// `subscribe`/`getSnapshot` (the shape useSyncExternalStore wants) and only re-renders when the
// frame or the play state changes, never for pose data.

export interface PlayheadState {
  readonly frame: number;
  readonly nFrames: number;
  readonly fps: number;
  readonly playing: boolean;
}

type Listener = () => void;

export class Playhead {
  private time = 0; // seconds into the take, [0, nFrames / fps)
  private state: PlayheadState;
  private readonly listeners = new Set<Listener>();

  constructor(nFrames = 0, fps = 20) {
    this.state = { frame: 0, nFrames, fps, playing: false };
  }

  get frame(): number {
    return this.state.frame;
  }
  get nFrames(): number {
    return this.state.nFrames;
  }
  get fps(): number {
    return this.state.fps;
  }
  get playing(): boolean {
    return this.state.playing;
  }

  readonly getSnapshot = (): PlayheadState => this.state;

  readonly subscribe = (listener: Listener): (() => void) => {
    this.listeners.add(listener);
    return () => this.listeners.delete(listener);
  };

  /** A new take: back to frame 0, keeping the play state. */
  reset(nFrames: number, fps: number): void {
    if (!Number.isInteger(nFrames) || nFrames < 0) throw new RangeError(`bad nFrames ${nFrames}`);
    if (!(fps > 0)) throw new RangeError(`bad fps ${fps}`);
    this.time = 0;
    this.set({ frame: 0, nFrames, fps, playing: this.state.playing && nFrames > 1 });
  }

  play(): void {
    if (this.state.nFrames > 1) this.set({ ...this.state, playing: true });
  }

  pause(): void {
    this.set({ ...this.state, playing: false });
  }

  toggle(): void {
    if (this.state.playing) this.pause();
    else this.play();
  }

  /** Shows exactly `frame` (clamped to the take). */
  seek(frame: number): void {
    const last = Math.max(this.state.nFrames - 1, 0);
    const f = Math.min(Math.max(Math.round(frame), 0), last);
    this.time = f / this.state.fps;
    this.set({ ...this.state, frame: f });
  }

  /** One frame forward or back, wrapping round the ends; pauses, as stepping means looking closely. */
  step(delta: number): void {
    const n = this.state.nFrames;
    if (n === 0) return;
    this.pause();
    this.seek((((this.state.frame + delta) % n) + n) % n);
  }

  /** Moves time on by `seconds` while playing, looping at the end. */
  advance(seconds: number): void {
    const { nFrames, fps, playing } = this.state;
    if (!playing || nFrames < 2 || !(seconds > 0)) return;
    const duration = nFrames / fps;
    this.time = (this.time + seconds) % duration;
    // The small epsilon keeps t = k / fps on frame k despite rounding in the division.
    const frame = Math.min(Math.floor(this.time * fps + 1e-9), nFrames - 1);
    if (frame !== this.state.frame) this.set({ ...this.state, frame });
  }

  private set(next: PlayheadState): void {
    const prev = this.state;
    if (
      prev.frame === next.frame &&
      prev.nFrames === next.nFrames &&
      prev.fps === next.fps &&
      prev.playing === next.playing
    ) {
      return;
    }
    this.state = next;
    for (const listener of this.listeners) listener();
  }
}
