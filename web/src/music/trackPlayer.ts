// The uploaded track played through WebAudio: the decoded buffer behind the small media interface that
// audioSync.ts drives. WebAudio rather than an <audio> element: the studio's Content-Security-Policy
// (RELIABILITY.md section 4) has no media-src for blob: URLs, and the buffer's clock is the audio
// hardware's, read to the sample. The cost: an AudioBufferSourceNode has no pitch correction, so a speed
// change shifts the pitch, as a tape would (PRESERVES_PITCH in audioSync.ts says so, the UI too).

import type { MediaLike } from './audioSync';

let shared: AudioContext | null = null;

/** The studio's one AudioContext, made on first use (browsers cap how many a page may open). */
export function audioContext(): AudioContext {
  shared ??= new AudioContext();
  return shared;
}

/** Decodes an uploaded file for playback (at the context's own rate); null when the browser cannot. */
export async function decodeForPlayback(bytes: ArrayBuffer): Promise<AudioBuffer | null> {
  try {
    return await audioContext().decodeAudioData(bytes.slice(0));
  } catch {
    return null;
  }
}

/** One track's playback: start, stop and seek by replacing the buffer source (a source plays once). */
export class BufferPlayer implements MediaLike {
  /** A buffer source cannot keep the pitch at another rate: always false. */
  preservesPitch = false;
  private source: AudioBufferSourceNode | null = null;
  private offset = 0; // track seconds at `startedAt` (or where it stopped)
  private startedAt = 0; // context seconds when the source started
  private rate = 1;

  constructor(
    private readonly context: AudioContext,
    private readonly buffer: AudioBuffer,
  ) {}

  get duration(): number {
    return this.buffer.duration;
  }

  get paused(): boolean {
    return this.source === null;
  }

  get ticking(): boolean {
    return this.source !== null && this.context.state === 'running';
  }

  get currentTime(): number {
    if (this.source === null) return this.offset;
    return this.offset + (this.context.currentTime - this.startedAt) * this.rate;
  }

  set currentTime(t: number) {
    const playing = this.source !== null;
    this.stopSource();
    this.offset = Math.min(Math.max(t, 0), this.buffer.duration);
    if (playing) this.startSource();
  }

  get playbackRate(): number {
    return this.rate;
  }

  set playbackRate(rate: number) {
    if (this.source !== null) {
      this.offset = this.currentTime;
      this.startedAt = this.context.currentTime;
      this.source.playbackRate.value = rate;
    }
    this.rate = rate;
  }

  play(): Promise<void> {
    if (this.source === null) this.startSource();
    // A context made before any user gesture starts suspended; Play is one.
    return this.context.state === 'suspended' ? this.context.resume() : Promise.resolve();
  }

  pause(): void {
    this.offset = this.currentTime;
    this.stopSource();
  }

  private startSource(): void {
    const source = this.context.createBufferSource();
    source.buffer = this.buffer;
    source.playbackRate.value = this.rate;
    source.connect(this.context.destination);
    this.startedAt = this.context.currentTime;
    source.start(0, this.offset);
    this.source = source;
  }

  private stopSource(): void {
    if (this.source === null) return;
    this.source.stop();
    this.source.disconnect();
    this.source = null;
  }
}
