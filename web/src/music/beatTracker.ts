// The page's own estimate of a track's beats, for when no backend answers POST /api/music/analyze:
// the same outputs (tempo, beats, downbeats, onset strength at the motion's frame rate) from decoded
// samples, in plain TypeScript (no WebAudio here: `analyzeTrack.ts` decodes, this module only counts).
//
// 1. Onset strength = spectral flux: log-compressed magnitude spectra (Hann window of about
//    WINDOW_S, hop HOP_S), the sum over bins of each bin's rise since the previous frame, minus its
//    local mean, half-wave rectified. Computed at 1 / HOP_S frames per second, finer than the motion's
//    20 fps, because a beat must land within 50 ms and one 20 fps frame is already 50 ms.
// 2. Tempo by autocorrelation of that envelope over the periods of limits.json `music.tempo_bpm`,
//    each lag's score helped by its double (a click track's true period has a peak at 2P too, its half
//    has none) and weighted by a log-normal prior around PRIOR_PERIOD_S (librosa's default start tempo),
//    which keeps an accented bar from winning over its beat.
// 3. Beats by dynamic programming (Ellis 2007, as librosa's beat_track): each frame's best predecessor
//    about one period back, penalised by TIGHTNESS × log(gap / period)², backtracked from the last
//    strong beat; each beat then moved to the interpolated peak of the envelope around it.
// 4. Tempo reported = 60 / the median beat interval (finer than the lag grid); downbeats as the
//    backend makes them: the phase of BEATS_PER_BAR whose beats carry the most onset energy.
// 5. Silence (peak below SILENCE_LEVEL) or a periodicity weaker than MIN_PERIODICITY: tempo null and
//    no beats, as the backend answers for silence, so the page offers its tempo field.

export const HOP_S = 0.01;
export const WINDOW_S = 0.04;
/** The log compression of magnitudes, log(1 + LOG_GAIN · |X|): flux then follows loudness ratios. */
const LOG_GAIN = 1000;
/** Seconds of the moving mean subtracted from the flux (a slowly rising level is not an onset). */
const LOCAL_MEAN_S = 0.25;
/** The tempo prior: a beat every half second (120 BPM, librosa's start_bpm), one octave wide. */
export const PRIOR_PERIOD_S = 0.5;
const PRIOR_OCTAVES = 1;
/** librosa's beat_track tightness: how strongly beats keep to the period. */
const TIGHTNESS = 100;
export const BEATS_PER_BAR = 4;
/** A track whose loudest sample stays below −80 dBFS is silent. */
export const SILENCE_DBFS = -80;
export const SILENCE_LEVEL = 10 ** (SILENCE_DBFS / 20);
/**
 * Normalised autocorrelation the best period must reach to count as a beat: click tracks reach 0.7-0.8,
 * white noise 0.004 (beatTracker.test.ts prints both).
 */
export const MIN_PERIODICITY = 0.25;

export interface BeatEstimate {
  readonly tempoBpm: number | null;
  readonly beatsS: readonly number[];
  readonly downbeatsS: readonly number[];
  /** Onset strength at `fps`, the largest 1 (all 0 for silence), ceil(duration × fps) values. */
  readonly onset: readonly number[];
  readonly fps: number;
  readonly durationS: number;
  /** Why there are no beats, when there are none. */
  readonly noBeat: 'silent' | 'no_periodicity' | null;
}

export interface TempoRange {
  readonly min: number;
  readonly max: number;
}

/** Bit-reversal permutation and twiddles of one FFT size, computed once per size. */
interface FftTables {
  readonly reverse: Uint32Array;
  readonly cos: Float64Array;
  readonly sin: Float64Array;
}
const tables = new Map<number, FftTables>();

function fftTables(n: number): FftTables {
  let t = tables.get(n);
  if (t === undefined) {
    const reverse = new Uint32Array(n);
    for (let i = 1, j = 0; i < n; i++) {
      let bit = n >> 1;
      for (; j & bit; bit >>= 1) j ^= bit;
      j ^= bit;
      reverse[i] = j;
    }
    const cos = new Float64Array(n / 2);
    const sin = new Float64Array(n / 2);
    for (let k = 0; k < n / 2; k++) {
      cos[k] = Math.cos((-2 * Math.PI * k) / n);
      sin[k] = Math.sin((-2 * Math.PI * k) / n);
    }
    t = { reverse, cos, sin };
    tables.set(n, t);
  }
  return t;
}

/** In-place iterative radix-2 FFT of (re, im); the length is a power of two. */
function fft(re: Float64Array, im: Float64Array): void {
  const n = re.length;
  const { reverse, cos, sin } = fftTables(n);
  for (let i = 1; i < n; i++) {
    const j = reverse[i];
    if (i < j) {
      let x = re[i];
      re[i] = re[j];
      re[j] = x;
      x = im[i];
      im[i] = im[j];
      im[j] = x;
    }
  }
  for (let len = 2; len <= n; len <<= 1) {
    const halfLen = len >> 1;
    const stride = n / len;
    for (let i = 0; i < n; i += len) {
      for (let k = 0; k < halfLen; k++) {
        const cr = cos[k * stride];
        const ci = sin[k * stride];
        const a = i + k;
        const b = a + halfLen;
        const tr = re[b] * cr - im[b] * ci;
        const ti = re[b] * ci + im[b] * cr;
        re[b] = re[a] - tr;
        im[b] = im[a] - ti;
        re[a] += tr;
        im[a] += ti;
      }
    }
  }
}

/** The FFT size: the power of two that covers WINDOW_S. */
function windowSize(sampleRate: number): number {
  let size = 1;
  while (size < sampleRate * WINDOW_S) size <<= 1;
  return size;
}

/**
 * How early the flux peaks before the onset that causes it: a quarter window, where the Hann window's
 * weight on a new sound rises fastest (measured on click tracks: 12 ms at 22.05 kHz).
 */
export function onsetLeadS(sampleRate: number): number {
  return windowSize(sampleRate) / sampleRate / 4;
}

/** Step 1: the onset envelope at 1 / HOP_S fps; frame i is centred on sample i × hop. */
export function spectralFlux(samples: Float32Array, sampleRate: number): Float64Array {
  const hop = sampleRate * HOP_S;
  const size = windowSize(sampleRate);
  const half = size >> 1;
  const bins = half + 1;
  const frames = Math.ceil(samples.length / hop);
  const window = new Float64Array(size);
  for (let k = 0; k < size; k++) window[k] = 0.5 - 0.5 * Math.cos((2 * Math.PI * k) / size);
  const re = new Float64Array(size);
  const im = new Float64Array(size);
  let prev = new Float64Array(bins);
  let cur = new Float64Array(bins);
  const flux = new Float64Array(frames);
  for (let i = 0; i < frames; i++) {
    const centre = Math.round(i * hop);
    for (let k = 0; k < size; k++) {
      const s = centre - half + k;
      re[k] = s >= 0 && s < samples.length ? samples[s] * window[k] : 0;
      im[k] = 0;
    }
    fft(re, im);
    let rise = 0;
    for (let k = 0; k < bins; k++) {
      cur[k] = Math.log1p(LOG_GAIN * Math.sqrt(re[k] * re[k] + im[k] * im[k]));
      // Before the first frame is silence, so a track that starts on a beat has an onset at 0.
      rise += Math.max(cur[k] - prev[k], 0);
    }
    flux[i] = rise;
    const swap = prev;
    prev = cur;
    cur = swap;
  }
  // Minus the local mean, half-wave rectified: only what rises above its surroundings is an onset.
  const r = Math.max(1, Math.round(LOCAL_MEAN_S / HOP_S / 2));
  const out = new Float64Array(frames);
  let sum = 0;
  let lo = 0; // the window is flux[lo..hi]
  let hi = -1;
  for (let i = 0; i < frames; i++) {
    while (hi < Math.min(i + r, frames - 1)) sum += flux[++hi];
    while (lo < i - r) sum -= flux[lo++];
    out[i] = Math.max(flux[i] - sum / (hi - lo + 1), 0);
  }
  return out;
}

/** Autocorrelation of `x` minus its mean at lags 0..maxLag (a constant level is no periodicity). */
function autocorrelation(x: Float64Array, maxLag: number): Float64Array {
  let mean = 0;
  for (const v of x) mean += v / x.length;
  const d = x.map((v) => v - mean);
  const acf = new Float64Array(maxLag + 1);
  for (let lag = 0; lag <= maxLag; lag++) {
    let s = 0;
    for (let i = lag; i < d.length; i++) s += d[i] * d[i - lag];
    acf[lag] = s;
  }
  return acf;
}

/** The vertex of the parabola through (−1, a), (0, b), (1, c): an offset in (−0.5, 0.5). */
function parabolicOffset(a: number, b: number, c: number): number {
  const d = a - 2 * b + c;
  return d < 0 ? Math.min(Math.max((0.5 * (a - c)) / d, -0.5), 0.5) : 0;
}

/** Step 2: the beat period in envelope frames, and how periodic the envelope is (0..1). */
export function estimatePeriod(
  envelope: Float64Array,
  tempo: TempoRange,
): { period: number; strength: number } {
  const fps = 1 / HOP_S;
  const minLag = Math.max(1, Math.floor((60 * fps) / tempo.max));
  const maxLag = Math.ceil((60 * fps) / tempo.min);
  const acf = autocorrelation(envelope, Math.min(2 * maxLag + 1, Math.max(envelope.length - 1, 0)));
  const at = (lag: number): number => (lag < acf.length ? acf[lag] : 0);
  if (!(at(0) > 0)) return { period: 0, strength: 0 };
  let best = -1;
  let bestScore = -Infinity;
  for (let lag = minLag; lag <= Math.min(maxLag, acf.length - 2); lag++) {
    const octaves = Math.log2((lag * HOP_S) / PRIOR_PERIOD_S) / PRIOR_OCTAVES;
    const score = (at(lag) + 0.5 * at(2 * lag)) * Math.exp(-0.5 * octaves * octaves);
    if (score > bestScore) {
      bestScore = score;
      best = lag;
    }
  }
  if (best < 0) return { period: 0, strength: 0 };
  const period = best + parabolicOffset(at(best - 1), at(best), at(best + 1));
  return { period, strength: at(best) / at(0) };
}

/** Step 3: beat frames (fractional) by dynamic programming on the envelope, for a period in frames. */
export function trackBeats(envelope: Float64Array, period: number): number[] {
  const n = envelope.length;
  if (n === 0 || !(period > 1)) return [];
  // librosa: the envelope smoothed by a Gaussian of period / 32 and scaled by its deviation.
  const sigma = Math.max(period / 32, 0.5);
  const radius = Math.ceil(3 * sigma);
  const local = new Float64Array(n);
  for (let i = 0; i < n; i++) {
    let s = 0;
    for (let k = -radius; k <= radius; k++) {
      const j = i + k;
      if (j >= 0 && j < n) s += envelope[j] * Math.exp(-(k * k) / (2 * sigma * sigma));
    }
    local[i] = s;
  }
  let mean = 0;
  for (const v of local) mean += v / n;
  let dev = 0;
  for (const v of local) dev += ((v - mean) * (v - mean)) / n;
  const scale = Math.sqrt(dev) || 1;
  for (let i = 0; i < n; i++) local[i] /= scale;

  const score = new Float64Array(n);
  const back = new Int32Array(n).fill(-1);
  const lo = Math.round(period / 2);
  const hi = Math.round(2 * period);
  for (let t = 0; t < n; t++) {
    let best = 0;
    let arg = -1;
    for (let gap = lo; gap <= hi && t - gap >= 0; gap++) {
      const l = Math.log(gap / period);
      const v = score[t - gap] - TIGHTNESS * l * l;
      if (arg < 0 || v > best) {
        best = v;
        arg = t - gap;
      }
    }
    score[t] = local[t] + (arg >= 0 ? Math.max(best, 0) : 0);
    back[t] = arg >= 0 && best > 0 ? arg : -1;
  }
  // The last beat: the last local maximum of the cumulative score above half the maxima's median.
  const peaks: number[] = [];
  for (let t = 1; t < n - 1; t++) if (score[t] > score[t - 1] && score[t] >= score[t + 1]) peaks.push(t);
  if (peaks.length === 0) return [];
  const values = peaks.map((t) => score[t]).sort((a, b) => a - b);
  const threshold = 0.5 * values[values.length >> 1];
  let last = peaks[peaks.length - 1];
  for (let k = peaks.length - 1; k >= 0; k--) {
    if (score[peaks[k]] >= threshold) {
      last = peaks[k];
      break;
    }
  }
  const frames: number[] = [];
  for (let t = last; t >= 0; t = back[t]) frames.push(t);
  frames.reverse();
  // Beats where the envelope is weak at the start and the end are the grid running on, not beats.
  let rms = 0;
  for (const t of frames) rms += (local[t] * local[t]) / frames.length;
  const weak = 0.5 * Math.sqrt(rms);
  let a = 0;
  let b = frames.length;
  while (a < b && local[frames[a]] < weak) a++;
  while (b > a && local[frames[b - 1]] < weak) b--;
  // Each beat on the interpolated peak of the raw envelope within a tenth of a period of it.
  const reach = Math.max(1, Math.round(period / 10));
  return frames.slice(a, b).map((t) => {
    let peak = t;
    for (let j = Math.max(0, t - reach); j <= Math.min(n - 1, t + reach); j++) {
      if (envelope[j] > envelope[peak]) peak = j;
    }
    if (peak <= 0 || peak >= n - 1) return peak;
    return peak + parabolicOffset(envelope[peak - 1], envelope[peak], envelope[peak + 1]);
  });
}

/** Step 4: every BEATS_PER_BAR-th beat from the phase whose beats have the most onset energy. */
export function pickDownbeats(beatFrames: readonly number[], envelope: Float64Array): number[] {
  if (beatFrames.length === 0) return [];
  const energy = new Float64Array(BEATS_PER_BAR);
  beatFrames.forEach((f, i) => {
    // The onset's peak near the beat: its energy spreads over the frames around it.
    let peak = 0;
    for (let j = Math.round(f) - 2; j <= Math.round(f) + 2; j++) peak = Math.max(peak, envelope[j] ?? 0);
    energy[i % BEATS_PER_BAR] += peak;
  });
  let phase = 0;
  for (let p = 1; p < BEATS_PER_BAR; p++) if (energy[p] > energy[phase]) phase = p;
  return beatFrames.filter((_, i) => i % BEATS_PER_BAR === phase);
}

/** The envelope pooled to `fps` (the loudest onset of each output frame), the largest 1. */
function pooledOnset(envelope: Float64Array, fps: number, durationS: number): number[] {
  const n = Math.ceil(durationS * fps - 1e-9);
  const out = new Array<number>(n).fill(0);
  const per = 1 / HOP_S / fps;
  for (let f = 0; f < n; f++) {
    const from = Math.max(0, Math.round((f - 0.5) * per));
    const to = Math.min(envelope.length, Math.round((f + 0.5) * per));
    for (let i = from; i < to; i++) out[f] = Math.max(out[f], envelope[i]);
  }
  const top = Math.max(0, ...out);
  return top > 0 ? out.map((v) => v / top) : out;
}

function median(values: number[]): number {
  const s = [...values].sort((a, b) => a - b);
  const h = s.length >> 1;
  return s.length % 2 ? s[h] : (s[h - 1] + s[h]) / 2;
}

/** Steps 1-5 on a mono signal. */
export function estimateBeats(
  samples: Float32Array,
  sampleRate: number,
  tempo: TempoRange,
  fps: number,
): BeatEstimate {
  const durationS = samples.length / sampleRate;
  let peak = 0;
  for (const s of samples) peak = Math.max(peak, Math.abs(s));
  const envelope = peak < SILENCE_LEVEL ? new Float64Array(0) : spectralFlux(samples, sampleRate);
  const onset = pooledOnset(envelope, fps, durationS);
  const none = (noBeat: BeatEstimate['noBeat']): BeatEstimate => ({
    tempoBpm: null,
    beatsS: [],
    downbeatsS: [],
    onset,
    fps,
    durationS,
    noBeat,
  });
  if (peak < SILENCE_LEVEL || !envelope.some((v) => v > 0)) return none('silent');
  const { period, strength } = estimatePeriod(envelope, tempo);
  if (strength < MIN_PERIODICITY) return none('no_periodicity');
  const beats = trackBeats(envelope, period);
  if (beats.length < 2) return none('no_periodicity');
  // The period over the whole grid: the span divided by the beats in it (a gap of about two periods
  // is a missed beat and counts two), finer than any one interval of the jittery peak positions.
  const gaps = beats.slice(1).map((f, i) => f - beats[i]);
  const typical = median(gaps);
  const count = gaps.reduce((sum, g) => sum + Math.max(1, Math.round(g / typical)), 0);
  const periodS = ((beats[beats.length - 1] - beats[0]) / count) * HOP_S;
  const lead = onsetLeadS(sampleRate);
  const toSeconds = (f: number): number => f * HOP_S + lead;
  return {
    tempoBpm: 60 / periodS,
    beatsS: beats.map(toSeconds),
    downbeatsS: pickDownbeats(beats, envelope).map(toSeconds),
    onset,
    fps,
    durationS,
    noBeat: null,
  };
}
