import { describe, expect, it } from 'vitest';
import { Playhead } from '../timeline/playhead';
import { AudioSync, DRIFT_S, PRESERVES_PITCH, type MediaLike } from './audioSync';

/** A media element whose clock the test moves by hand; it counts the seeks it was asked for. */
class FakeMedia implements MediaLike {
  playbackRate = 1;
  preservesPitch = false;
  paused = true;
  seeks = 0;
  private clock = 0;
  constructor(readonly duration: number) {}
  get currentTime(): number {
    return this.clock;
  }
  set currentTime(t: number) {
    this.clock = t;
    this.seeks++;
  }
  play(): Promise<void> {
    this.paused = false;
    return Promise.resolve();
  }
  pause(): void {
    this.paused = true;
  }
  get ticking(): boolean {
    return !this.paused;
  }
  /** Plays `seconds` of wall time at its rate. */
  run(seconds: number): void {
    if (!this.paused) this.clock += seconds * this.playbackRate;
  }
}

function setup(frames = 400, audioS = 30): { playhead: Playhead; media: FakeMedia; sync: AudioSync } {
  const playhead = new Playhead(frames, 20);
  const media = new FakeMedia(audioS);
  return { playhead, media, sync: new AudioSync(playhead, media) };
}

/** Both clocks on by `seconds` in steps of a display frame. */
function play(playhead: Playhead, media: FakeMedia, seconds: number): void {
  for (let t = 0; t < seconds; t += 1 / 60) {
    playhead.advance(1 / 60);
    media.run(1 / 60);
  }
}

describe('the audio follows the playhead', () => {
  it('plays and pauses with it, keeps the pitch, and stays within the drift bound', () => {
    const { playhead, media } = setup();
    expect(media.preservesPitch).toBe(PRESERVES_PITCH);
    playhead.play();
    expect(media.paused).toBe(false);
    play(playhead, media, 3);
    expect(Math.abs(media.currentTime - playhead.seconds)).toBeLessThan(DRIFT_S);
    playhead.pause();
    expect(media.paused).toBe(true);
    expect(media.currentTime).toBeCloseTo(playhead.seconds, 6);
  });

  it('follows a scrub while paused, and a scrub while playing', () => {
    const { playhead, media } = setup();
    playhead.seek(200);
    expect(media.currentTime).toBeCloseTo(10, 6);
    playhead.play();
    play(playhead, media, 1);
    playhead.seek(40);
    expect(media.currentTime).toBeCloseTo(2, 6);
    expect(media.paused).toBe(false);
  });

  it('follows the loop back to the start and a speed change', () => {
    const { playhead, media } = setup(100);
    playhead.play();
    playhead.setSpeed(2);
    expect(media.playbackRate).toBe(2);
    play(playhead, media, 2.7); // 5.4 s of a 5 s clip at 2x: wrapped once
    expect(playhead.seconds).toBeLessThan(1);
    expect(Math.abs(media.currentTime - playhead.seconds)).toBeLessThan(DRIFT_S);
  });

  it('re-seats an audio that starts late, without a seek on every frame', () => {
    const { playhead, media } = setup();
    playhead.play();
    media.pause(); // the element had not started yet
    play(playhead, media, 0.5);
    const seeks = media.seeks;
    play(playhead, media, 5);
    expect(media.seeks - seeks).toBeLessThanOrEqual(2);
    expect(Math.abs(media.currentTime - playhead.seconds)).toBeLessThan(DRIFT_S);
  });

  it('lets the playhead keep to the audio clock when the viewer frames come late', () => {
    const { playhead, media, sync } = setup();
    playhead.play();
    for (let k = 0; k < 10; k++) {
      media.run(0.3); // the sound card plays 0.3 s ...
      playhead.advance(0.1); // ... while the viewer, capped, steps 0.1 s
    }
    expect(playhead.seconds).toBeCloseTo(3, 6);
    expect(playhead.frame).toBe(60);
    // without a ticking audio (a suspended context, the view elsewhere) the wall clock leads again
    sync.setActive(false);
    playhead.play();
    playhead.advance(0.1);
    expect(playhead.seconds).toBeCloseTo(3.1, 6);
    sync.dispose();
    playhead.advance(0.1);
    expect(playhead.seconds).toBeCloseTo(3.2, 6);
  });

  it('is silent past the end of the audio and while inactive', () => {
    const { playhead, media, sync } = setup(400, 2);
    playhead.play();
    play(playhead, media, 2.5);
    expect(media.paused).toBe(true);
    playhead.seek(0);
    play(playhead, media, 0.2);
    expect(media.paused).toBe(false);
    sync.setActive(false);
    expect(media.paused).toBe(true);
    sync.dispose();
  });
});
