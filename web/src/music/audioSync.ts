// The track's audio and the playhead, kept together. The playhead decides where playback is (play,
// pause, a scrub, the loop's wrap, the speed); on every change the player is told where to be:
// - paused: paused, at the playhead's time (a scrub moves the audio with it);
// - playing: playing at the playhead's speed, re-seated when it is more than DRIFT_S from the playhead
//   (a scrub while playing, the loop's jump back to 0);
// - past the audio's end, or while the view shows something other than the generated clip: silent.
// While the audio plays, the playhead's time is the audio's (Playhead.followClock): the sound card's
// clock is exact, the viewer's frames are not (a busy page drops them, and a step longer than the
// viewer's cap would lose time), so the skeleton keeps to the music rather than the music to it.
// Speed changes the pitch (PRESERVES_PITCH false): the track plays through WebAudio (trackPlayer.ts),
// whose buffer source has no pitch correction; at 0.5x the song is slower and an octave lower.

import type { Playhead } from '../timeline/playhead';

/** The part of HTMLMediaElement the sync drives (a fake one in the tests). */
export interface MediaLike {
  currentTime: number;
  playbackRate: number;
  preservesPitch: boolean;
  readonly paused: boolean;
  /** Playing and its clock moving (a suspended audio context holds its clock still). */
  readonly ticking: boolean;
  readonly duration: number;
  play(): Promise<void>;
  pause(): void;
}

export const PRESERVES_PITCH: boolean = false;
/** The largest lag the audio may have before it is re-seated (a seek is an audible skip: not for less). */
export const DRIFT_S = 0.04;

export class AudioSync {
  private active = true;
  private readonly off: () => void;

  constructor(
    private readonly playhead: Playhead,
    private readonly media: MediaLike,
  ) {
    this.off = playhead.subscribe(() => this.follow());
    playhead.followClock(() => this.audioTime());
    this.follow();
  }

  /** Whether the audio belongs to what the view shows (the generated clip). */
  setActive(active: boolean): void {
    this.active = active;
    this.follow();
  }

  /** The audio's time while it leads playback, else null. */
  private audioTime(): number | null {
    const { media } = this;
    return this.active && media.ticking && media.currentTime < media.duration ? media.currentTime : null;
  }

  /** Puts the player where the playhead is; runs on every playhead change. */
  follow(): void {
    const { media, playhead } = this;
    media.preservesPitch = PRESERVES_PITCH;
    if (media.playbackRate !== playhead.speed) media.playbackRate = playhead.speed;
    const t = playhead.seconds;
    const inside = Number.isFinite(media.duration) ? t < media.duration : true;
    if (!this.active || !playhead.playing || !inside) {
      if (!media.paused) media.pause();
      if (this.active && inside && Math.abs(media.currentTime - t) > 1e-3) media.currentTime = t;
      return;
    }
    if (media.paused) {
      media.currentTime = t;
      // A page without a user gesture yet may refuse to play: the motion goes on without sound.
      void media.play().catch(() => undefined);
    } else if (media.ticking && Math.abs(media.currentTime - t) > DRIFT_S) {
      media.currentTime = t;
    }
  }

  dispose(): void {
    this.off();
    this.playhead.followClock(null);
    if (!this.media.paused) this.media.pause();
  }
}
