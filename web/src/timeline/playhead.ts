// Where playback is: a frame index, playing or not, at a speed, looping (or stopping) at the end of
// one clip's frames. A clip may grow while it plays (streamed generation: `extend`). Pure (no DOM,
// no clock of its own): the viewer's clock calls `advance`, the UI reads snapshots through
// `subscribe`/`getSnapshot` (the shape useSyncExternalStore wants) and only re-renders when the
// frame or the play state changes, never for pose data.

export interface PlayheadState {
  readonly frame: number;
  readonly nFrames: number;
  readonly fps: number;
  readonly playing: boolean;
  /** Playback rate, SPEED_MIN to SPEED_MAX (1 = real time). */
  readonly speed: number;
  /** At the end: back to the start (true) or stop on the last frame. */
  readonly loop: boolean;
}

export const SPEED_MIN = 0.25;
export const SPEED_MAX = 2;

type Listener = () => void;

export class Playhead {
  private time = 0; // seconds into the take, [0, nFrames / fps)
  private clock: (() => number | null) | null = null;
  private state: PlayheadState;
  private readonly listeners = new Set<Listener>();

  constructor(nFrames = 0, fps = 20) {
    this.state = { frame: 0, nFrames, fps, playing: false, speed: 1, loop: true };
  }

  get frame(): number {
    return this.state.frame;
  }
  /** Seconds into the take, finer than the frame (music/audioSync.ts keeps the audio there). */
  get seconds(): number {
    return this.time;
  }

  /**
   * An outside clock that playing follows instead of the wall clock while it answers a time (the
   * music's audio: its clock is the sound card's, and the viewer's frames may come late); null, or a
   * clock that answers null, leaves the wall clock in charge.
   */
  followClock(clock: (() => number | null) | null): void {
    this.clock = clock;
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
  get speed(): number {
    return this.state.speed;
  }
  get loop(): boolean {
    return this.state.loop;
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
    this.set({ ...this.state, frame: 0, nFrames, fps, playing: this.state.playing && nFrames > 1 });
  }

  /**
   * The same clip, now `nFrames` long (more frames arrived, or a regenerated tail is shorter): the
   * frame on screen stays where it is when it still exists.
   */
  extend(nFrames: number): void {
    if (!Number.isInteger(nFrames) || nFrames < 0) throw new RangeError(`bad nFrames ${nFrames}`);
    const last = Math.max(nFrames - 1, 0);
    const frame = Math.min(this.state.frame, last);
    if (frame !== this.state.frame) this.time = frame / this.state.fps;
    this.set({ ...this.state, frame, nFrames, playing: this.state.playing && nFrames > 1 });
  }

  /** Sets the rate, clamped to SPEED_MIN..SPEED_MAX. */
  setSpeed(speed: number): void {
    const s = Number.isFinite(speed) ? Math.min(Math.max(speed, SPEED_MIN), SPEED_MAX) : 1;
    this.set({ ...this.state, speed: s });
  }

  setLoop(loop: boolean): void {
    this.set({ ...this.state, loop });
  }

  play(): void {
    const { nFrames, frame, loop } = this.state;
    if (nFrames < 2) return;
    // Play at the end of a clip that does not loop: from the start again.
    if (!loop && frame === nFrames - 1) this.seek(0);
    this.set({ ...this.state, playing: true });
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

  /** Moves time on by `seconds` of wall time while playing (times the speed), looping or stopping at the end. */
  advance(seconds: number): void {
    const { nFrames, fps, playing, speed, loop } = this.state;
    if (!playing || nFrames < 2 || !(seconds > 0)) return;
    const duration = nFrames / fps;
    const t = this.clock?.() ?? this.time + seconds * speed;
    if (t >= duration && !loop) {
      this.time = (nFrames - 1) / fps;
      this.set({ ...this.state, frame: nFrames - 1, playing: false });
      return;
    }
    this.time = t % duration;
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
      prev.playing === next.playing &&
      prev.speed === next.speed &&
      prev.loop === next.loop
    ) {
      return;
    }
    this.state = next;
    for (const listener of this.listeners) listener();
  }
}
