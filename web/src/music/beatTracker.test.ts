import { describe, expect, it } from 'vitest';
import { LIMITS } from '../core/limits';
import { estimateBeats, estimatePeriod, MIN_PERIODICITY, spectralFlux } from './beatTracker';

const SR = 22050;
const FPS = LIMITS.music.onset_fps;
const TEMPO = LIMITS.music.tempo_bpm;
const TOLERANCE_S = 0.05;

/** A click track: 10 ms bursts of a decaying 1 kHz tone, the first beat of each bar twice as loud. */
function clickTrack(
  bpm: number,
  seconds: number,
  offsetS = 0,
  sampleRate = SR,
): { samples: Float32Array; clicks: number[]; bars: number[] } {
  const samples = new Float32Array(Math.round(seconds * sampleRate));
  const clicks: number[] = [];
  const bars: number[] = [];
  for (let k = 0, t = offsetS; t < seconds - 0.05; k++, t = offsetS + (k * 60) / bpm) {
    clicks.push(t);
    if (k % 4 === 0) bars.push(t);
    const gain = k % 4 === 0 ? 0.8 : 0.4;
    const start = Math.round(t * sampleRate);
    for (let i = 0; i < 0.01 * sampleRate && start + i < samples.length; i++) {
      samples[start + i] +=
        gain * Math.sin((2 * Math.PI * 1000 * i) / sampleRate) * Math.exp(-i / (0.003 * sampleRate));
    }
  }
  return { samples, clicks, bars };
}

/** A deterministic uniform noise source (mulberry32). */
function noise(n: number, level: number, seed = 1): Float32Array {
  let a = seed;
  const out = new Float32Array(n);
  for (let i = 0; i < n; i++) {
    a = (a + 0x6d2b79f5) | 0;
    let t = Math.imul(a ^ (a >>> 15), 1 | a);
    t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
    out[i] = level * (2 * (((t ^ (t >>> 14)) >>> 0) / 4294967296) - 1);
  }
  return out;
}

function nearest(t: number, times: readonly number[]): number {
  return Math.min(...times.map((u) => Math.abs(u - t)));
}

describe('the page beat tracker on click tracks', () => {
  for (const [bpm, offset] of [
    [90, 0],
    [120, 0],
    [140, 0],
    [120, 0.3],
  ]) {
    it(`finds ${bpm} BPM (first click at ${offset} s): tempo within 2 %, beats within 50 ms`, () => {
      const { samples, clicks, bars } = clickTrack(bpm, 20, offset);
      const est = estimateBeats(samples, SR, TEMPO, FPS);
      expect(est.noBeat).toBeNull();
      expect(Math.abs((est.tempoBpm ?? 0) / bpm - 1)).toBeLessThan(0.02);
      const worst = Math.max(...clicks.map((c) => nearest(c, est.beatsS)));
      console.log(
        `${bpm} BPM from ${offset} s: tempo ${est.tempoBpm?.toFixed(2)}, worst click-to-beat ${(1000 * worst).toFixed(1)} ms`,
      );
      const hit = clicks.filter((c) => nearest(c, est.beatsS) <= TOLERANCE_S).length;
      expect(hit / clicks.length).toBeGreaterThanOrEqual(0.95);
      for (const b of est.beatsS) expect(nearest(b, clicks)).toBeLessThanOrEqual(TOLERANCE_S);
      const down = bars.filter((c) => nearest(c, est.downbeatsS) <= TOLERANCE_S).length;
      expect(down / bars.length).toBeGreaterThanOrEqual(0.8);
      expect(est.onset.length).toBe(Math.ceil(20 * FPS));
      expect(Math.max(...est.onset)).toBe(1);
    });
  }

  it('works at 44.1 kHz too (a larger window, its own onset lead)', () => {
    const rate = 44100;
    const { samples, clicks } = clickTrack(120, 10, 0.2, rate);
    const est = estimateBeats(samples, rate, TEMPO, FPS);
    expect(Math.abs((est.tempoBpm ?? 0) / 120 - 1)).toBeLessThan(0.02);
    for (const c of clicks) expect(nearest(c, est.beatsS)).toBeLessThanOrEqual(TOLERANCE_S);
  });

  it('reports the worst beat error it makes', () => {
    const { samples, clicks } = clickTrack(120, 20);
    const est = estimateBeats(samples, SR, TEMPO, FPS);
    const worst = Math.max(...clicks.map((c) => nearest(c, est.beatsS)));
    console.log(
      `worst click-to-beat distance at 120 BPM: ${(1000 * worst).toFixed(1)} ms, tempo ${est.tempoBpm}`,
    );
    expect(worst).toBeLessThan(TOLERANCE_S);
  });

  it('says silent for digital silence and for a track under -80 dBFS', () => {
    expect(estimateBeats(new Float32Array(SR * 5), SR, TEMPO, FPS).noBeat).toBe('silent');
    expect(estimateBeats(noise(SR * 5, 5e-5), SR, TEMPO, FPS).noBeat).toBe('silent');
  });

  it('finds no beat in white noise, far under the periodicity of a click track', () => {
    const white = noise(SR * 10, 0.3);
    const strength = (x: Float32Array): number => estimatePeriod(spectralFlux(x, SR), TEMPO).strength;
    const noiseStrength = strength(white);
    const clickStrength = strength(clickTrack(120, 10).samples);
    console.log(
      `periodicity: white noise ${noiseStrength.toFixed(3)}, 120 BPM clicks ${clickStrength.toFixed(3)}`,
    );
    expect(noiseStrength).toBeLessThan(MIN_PERIODICITY / 2);
    expect(clickStrength).toBeGreaterThan(2 * MIN_PERIODICITY);
    const est = estimateBeats(white, SR, TEMPO, FPS);
    expect(est.noBeat).toBe('no_periodicity');
    expect(est.beatsS).toEqual([]);
    expect(est.tempoBpm).toBeNull();
  });
});
