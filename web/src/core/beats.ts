/**
 * The per-frame beat signal: a port of the music side of `model_export/amd/core/beats.py`, whose module
 * docstring is THE contract (the motion side and the random control stay in Python: the page only has
 * music). Held to testdata/beats.json.
 *
 * 1. Frames at FPS = 20; beat positions are floats in frames (beat time × FPS).
 * 2. Beats sorted; one closer than MIN_BEAT_GAP_FRAMES = 0.5 to the last kept beat is dropped; non-finite
 *    beats throw. Fewer than MIN_BEATS = 2 beats: every channel 0 and the mask 0.
 * 3. Channels (frame-major, 4 per frame; mask 1 on every frame otherwise):
 *    0, 1 sin(2π phase), cos(2π phase): phase = (f − b_k) / (b_{k+1} − b_k) between consecutive beats,
 *         frac((f − b_0) / (b_1 − b_0)) before the first, frac((f − b_{n−1}) / (b_{n−1} − b_{n−2})) from
 *         the last on;
 *    2    pulse = max_k exp(−(f − b_k)² / (2 · PULSE_SIGMA_FRAMES²)), PULSE_SIGMA_FRAMES = 2;
 *    3    accent = envelope / max(envelope) (0 when that max is ≤ 0 or not finite), clipped to [0, 1].
 * 4. gaussianSmooth = scipy gaussian_filter1d: radius floor(4σ + 0.5), normalised weights, mode reflect.
 * 5. Music: beats = (beat times ∪ downbeats) × FPS; energy = onset strength cut or zero-padded to
 *    nFrames, negative or non-finite values 0, smoothed with ENVELOPE_SIGMA_FRAMES = 5.
 * And the scoring of a played clip (amd.eval.metrics, Bailando): `kinematicBeats` (calc_db: strict local
 * minima of the mean joint speed smoothed with σ = KINEMATIC_BEAT_SIGMA = 5) and `beatAlignScore` (BA: the
 * mean over music beats of exp(−d² / (2σ²)), d the distance to the nearest dance beat, σ = 3 frames).
 */

export const FPS = 20;
export const N_CHANNELS = 4;
export const MIN_BEATS = 2;
export const MIN_BEAT_GAP_FRAMES = 0.5;
export const PULSE_SIGMA_FRAMES = 2.0;
export const ENVELOPE_SIGMA_FRAMES = 5.0;
export const SMOOTH_TRUNCATE = 4.0;
export const KINEMATIC_BEAT_SIGMA = 5.0; // Bailando calc_db: gaussian_filter(kinetic_vel, 5)
export const BEAT_ALIGN_SIGMA = 3.0; // Bailando BA: exp(-d^2 / 2 / 9)

/** The denoiser's music slot for one clip: channels (nFrames × 4, frame-major) and mask (nFrames). */
export interface BeatSignal {
  channels: Float64Array;
  mask: Float64Array;
  beats: Float64Array; // the beat positions used (rule 2), in frames
}

/** Rule 4: scipy.ndimage.gaussian_filter1d(x, sigma) with its defaults (reflect, truncate 4). */
export function gaussianSmooth(x: ArrayLike<number>, sigma: number): Float64Array {
  const n = x.length;
  const a = Float64Array.from(x);
  if (n === 0 || sigma <= 0) return a;
  const r = Math.floor(SMOOTH_TRUNCATE * sigma + 0.5);
  const w = new Float64Array(2 * r + 1);
  let sum = 0;
  for (let k = 0; k <= 2 * r; k++) {
    const i = k - r;
    w[k] = Math.exp(-(i * i) / (2 * sigma * sigma));
    sum += w[k];
  }
  for (let k = 0; k <= 2 * r; k++) w[k] /= sum;
  const out = new Float64Array(n);
  for (let k = 0; k <= 2 * r; k++) {
    for (let i = 0; i < n; i++) {
      // reflect: period 2n, the second half mirrored (d c b a | a b c d | d c b a)
      let m = (((i + k - r) % (2 * n)) + 2 * n) % (2 * n);
      if (m >= n) m = 2 * n - 1 - m;
      out[i] += w[k] * a[m];
    }
  }
  return out;
}

/** Rule 2: sorted, near-duplicates dropped. */
export function cleanBeats(beatFrames: ArrayLike<number>): Float64Array {
  const b = Array.from(beatFrames);
  if (!b.every(Number.isFinite)) throw new RangeError('beat positions must be finite');
  b.sort((p, q) => p - q);
  const kept: number[] = [];
  for (const v of b) {
    if (kept.length === 0 || v - kept[kept.length - 1] >= MIN_BEAT_GAP_FRAMES) kept.push(v);
  }
  return Float64Array.from(kept);
}

/** Rules 2 and 3, the builder shared by every source: envelope is the smoothed energy, nFrames long. */
export function beatChannels(
  beatFrames: ArrayLike<number>,
  envelope: ArrayLike<number>,
  nFrames: number,
): BeatSignal {
  if (!Number.isInteger(nFrames) || nFrames < 0) throw new RangeError(`nFrames must be >= 0, got ${nFrames}`);
  if (envelope.length !== nFrames) {
    throw new RangeError(`envelope has ${envelope.length} frames, expected ${nFrames}`);
  }
  const beats = cleanBeats(beatFrames);
  const channels = new Float64Array(nFrames * N_CHANNELS);
  const n = beats.length;
  if (n < MIN_BEATS) return { channels, mask: new Float64Array(nFrames), beats };
  let top = -Infinity;
  for (let f = 0; f < nFrames; f++) top = Math.max(top, envelope[f]);
  const accent = Number.isFinite(top) && top > 0;
  let k = -1; // the last beat at or before f (numpy: searchsorted(beats, f, 'right') - 1)
  for (let f = 0; f < nFrames; f++) {
    while (k + 1 < n && beats[k + 1] <= f) k++;
    const lo = Math.min(Math.max(k, 0), n - 2);
    const start = k < 0 ? beats[0] : k >= n - 1 ? beats[n - 1] : beats[lo];
    const x = (f - start) / (beats[lo + 1] - beats[lo]);
    const phase = x - Math.floor(x);
    let pulse = 0;
    for (let j = 0; j < n; j++) {
      const d = f - beats[j];
      pulse = Math.max(pulse, Math.exp(-(d * d) / (2 * PULSE_SIGMA_FRAMES ** 2)));
    }
    const o = f * N_CHANNELS;
    channels[o] = Math.sin(2 * Math.PI * phase);
    channels[o + 1] = Math.cos(2 * Math.PI * phase);
    channels[o + 2] = pulse;
    channels[o + 3] = accent ? Math.min(Math.max(envelope[f] / top, 0), 1) : 0;
  }
  return { channels, mask: new Float64Array(nFrames).fill(1), beats };
}

/** Rule 5 (music): the signal of an analysed track; times in seconds, onset strength at 20 fps. */
export function musicBeatSignal(
  beatTimes: ArrayLike<number>,
  onsetStrength: ArrayLike<number>,
  nFrames: number,
  downbeats: ArrayLike<number> | null = null,
): BeatSignal {
  const times = [...Array.from(beatTimes), ...(downbeats === null ? [] : Array.from(downbeats))];
  const energy = new Float64Array(Math.max(nFrames, 0));
  for (let f = 0; f < Math.min(nFrames, onsetStrength.length); f++) {
    const v = onsetStrength[f];
    energy[f] = Number.isFinite(v) && v > 0 ? v : 0;
  }
  return beatChannels(
    times.map((t) => t * FPS),
    gaussianSmooth(energy, ENVELOPE_SIGMA_FRAMES),
    nFrames,
  );
}

/** 60 FPS / the median beat interval; 0 without an interval (the Python BeatSignal.tempo_bpm). */
export function tempoBpm(beats: ArrayLike<number>): number {
  if (beats.length < MIN_BEATS) return 0;
  const gaps: number[] = [];
  for (let i = 1; i < beats.length; i++) gaps.push(beats[i] - beats[i - 1]);
  gaps.sort((p, q) => p - q);
  const h = gaps.length >> 1;
  const median = gaps.length % 2 ? gaps[h] : (gaps[h - 1] + gaps[h]) / 2;
  return (60 * FPS) / median;
}

/**
 * Bailando's calc_db (amd.eval.metrics.kinematic_beats): joints flat (nFrames × J × 3, metres), the kinetic
 * velocity v_t = mean_j |p_{t+1} − p_t| (nFrames − 1 values) smoothed with σ = 5 (gaussianSmooth = scipy's
 * gaussian_filter), and its strict local minima (argrelextrema(v, np.less): the ends never count). Frames.
 */
export function kinematicBeats(
  joints: ArrayLike<number>,
  nFrames: number,
  sigma: number = KINEMATIC_BEAT_SIGMA,
): Int32Array {
  if (nFrames < 2) return new Int32Array(0);
  if (joints.length < nFrames * 3 || joints.length % (nFrames * 3) !== 0) {
    throw new RangeError(`joints hold ${joints.length} values, not nFrames (${nFrames}) × joints × 3`);
  }
  const nJoints = joints.length / (nFrames * 3);
  const stride = nJoints * 3;
  const vel = new Float64Array(nFrames - 1);
  for (let t = 0; t + 1 < nFrames; t++) {
    let sum = 0;
    for (let j = 0; j < nJoints; j++) {
      const a = t * stride + j * 3;
      const b = a + stride;
      const dx = joints[b] - joints[a];
      const dy = joints[b + 1] - joints[a + 1];
      const dz = joints[b + 2] - joints[a + 2];
      sum += Math.sqrt(dx * dx + dy * dy + dz * dz);
    }
    vel[t] = sum / nJoints;
  }
  const v = gaussianSmooth(vel, sigma);
  const beats: number[] = [];
  for (let i = 1; i + 1 < v.length; i++) if (v[i] < v[i - 1] && v[i] < v[i + 1]) beats.push(i);
  return Int32Array.from(beats);
}

/**
 * Bailando's Beat Align Score (amd.eval.metrics.beat_align_score): for each music beat the nearest dance
 * beat at d frames scores exp(−d² / (2σ²)); the mean over music beats. No music or no dance beat: 0.
 */
export function beatAlignScore(
  musicBeats: ArrayLike<number>,
  danceBeats: ArrayLike<number>,
  sigma: number = BEAT_ALIGN_SIGMA,
): number {
  if (musicBeats.length === 0 || danceBeats.length === 0) return 0;
  let total = 0;
  for (let i = 0; i < musicBeats.length; i++) {
    let best = Infinity;
    for (let k = 0; k < danceBeats.length; k++) {
      const d = danceBeats[k] - musicBeats[i];
      best = Math.min(best, d * d);
    }
    total += Math.exp(-best / (2 * sigma ** 2));
  }
  return total / musicBeats.length;
}
