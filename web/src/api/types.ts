// Generated from the server's /openapi.json by `npm run gen:api-types` (backend/amd_server/openapi_ts.py).
// Do not edit: `npm test` regenerates it and fails if this file differs.

export type AudioFormats = {
  codecs: { [key: string]: string[] };
  channels: CountRange;
  sample_rate_hz: CountRange;
};

export type Block = {
  /** code points after trimming leading/trailing Unicode Zs; no Cc, no lone surrogate; not normalised */
  prompt: string;
  duration_s: number;
  seed: number;
};

/** A stored clip: its spec and its motion. */
export type Clip = {
  spec: Spec;
  motion: Motion;
};

export type ClipCreated = {
  id: string;
  url: string;
};

export type ClipIdLimits = {
  bytes: number;
  length: number;
  last_chars: string;
};

export type CountRange = {
  min: number;
  max: number;
};

export type DecodeLimits = {
  deadline_s: number;
  address_space_bytes: number;
  threads: number;
};

export type DurationLimits = {
  min: number;
  max: number;
  step: number;
  /** |d/step - round(d/step)| <= step_tolerance */
  step_tolerance: number;
};

export type ErrorItem = {
  /** RFC 6901 pointer into the body; an unknown member is reported at its parent */
  pointer: string;
  code:
    | 'schema_violation'
    | 'prompt_empty'
    | 'prompt_too_long'
    | 'prompt_control_char'
    | 'empty_timeline'
    | 'too_many_blocks'
    | 'duration_out_of_range'
    | 'duration_off_step'
    | 'seed_out_of_range'
    | 'unknown_mode'
    | 'total_too_long'
    | 'invalid_motion'
    | 'invalid_music';
};

export type FragmentLimits = {
  encoded: number;
  decoded: number;
};

/** The clip of a spec: joints (metres, SMPL order) and features per frame at 20 fps, and its segments. */
export type GeneratedClip = {
  fps: number;
  /** frames x 22 joints x 3 */
  joints: number[][][];
  /** frames x 263, un-normalised */
  features: number[][];
  segments: Segment[];
  spec: { [key: string]: unknown };
  timings: Timings;
};

export type Health = {
  status: 'ok';
};

export type Limits = {
  source: string;
  prompt: PromptLimits;
  blocks: CountRange;
  duration_s: DurationLimits;
  seed: CountRange;
  modes: string[];
  total_motion_s: TotalLimits;
  motion: MotionLimits;
  json_body_bytes: number;
  json_max_depth: number;
  clip_body_bytes: number;
  share_fragment_bytes: FragmentLimits;
  audio_upload_bytes: number;
  audio_formats: AudioFormats;
  audio_decoded_s: number;
  decode: DecodeLimits;
  pool: PoolLimits;
  rate_per_ip: RateLimits;
  clip_id: ClipIdLimits;
  music: MusicLimits;
};

export type ModelFile = {
  url: string;
  bytes: number;
  /** Subresource Integrity form: sha384-<base64> */
  sha384: string;
};

/** The model version this server runs: its manifest as exported, and where each file is served. */
export type ModelInfo = {
  version: string;
  manifest: { [key: string]: unknown };
  /** denoiser.onnx, duration.onnx, stats.json, skeleton.json, text_encoder.onnx, tokenizer.json */
  files: { [key: string]: ModelFile };
};

/** Joint positions in metres, SMPL joint order, at the fixed frame rate. */
export type Motion = {
  fps: number;
  joints: number[][][];
};

export type MotionLimits = {
  joints: number;
  coords: number;
  fps: number;
  max_frames: number;
  /** the studio rounds joint positions to this before sending */
  precision_m: number;
};

/** A track's analysis for dance (issue 7; amd.core.music): beats, bars and the accent per frame. */
export type Music = {
  /** the file's name; no control characters */
  title?: string;
  tempo_bpm: number;
  /** seconds from the clip's start, ascending */
  beats: number[];
  /** bar lines */
  downbeats: number[];
  /** the accent at 20 fps from t = 0, quantised to 0..100 */
  onset: number[];
};

export type MusicAnalysis = {
  /** container recognised from the bytes: wav, flac, ogg, mp3 */
  format: string;
  codec: string;
  channels: number;
  sample_rate_hz: number;
  /** decoded duration */
  duration_s: number;
  /** null when no beat was found (silence) */
  tempo_bpm: number | null;
  /** beat times in seconds, ascending */
  beats_s: number[];
  /** the first beat of each bar (a subset of beats_s) */
  downbeats_s: number[];
  onset: OnsetEnvelope;
};

/** The spec's optional `music` (the track's analysis, issue 7): amd.core.music reads these. */
export type MusicLimits = {
  /** code points, no control characters */
  title_max_code_points: number;
  tempo_bpm: TimeRange;
  /** beat and downbeat times, seconds from the clip's start */
  time_s: TimeRange;
  max_beats: number;
  max_downbeats: number;
  onset_fps: number;
  onset_max_frames: number;
  /** Q: the accent is quantised to the integers 0..Q */
  onset_levels: number;
  /** beat times are rounded to 10^-time_decimals s */
  time_decimals: number;
};

export type OnsetEnvelope = {
  /** frames per second of `values` (the motion's frame rate) */
  fps: number;
  /** onset strength per frame, scaled so the largest is 1 */
  values: number[];
};

export type PoolLimits = {
  workers_per_cpu: number;
  queue_per_worker: number;
};

/** RFC 9457 problem details, as every non-2xx response carries them. */
export type Problem = {
  /** /problems/<code> */
  type: string;
  title: string;
  detail: string;
  status: number;
  code: string;
  request_id: string;
  /** only (and always) for validation_failed */
  errors?: ErrorItem[];
};

export type PromptLimits = {
  /** after trimming leading/trailing Unicode Zs */
  min_code_points: number;
  max_code_points: number;
};

export type RateLimits = {
  window_s: number;
  /** requests per window and bucket size, per socket address */
  quota: { [key: string]: number };
};

export type Segment = {
  prompt: string;
  /** first frame */
  start: number;
  /** frame after the last */
  end: number;
  /** what the model makes of the prompt */
  understanding?: { [key: string]: unknown } | null;
};

/** A timeline: prompt blocks and one transition mode per seam. */
export type Spec = {
  version: number;
  model: string;
  blocks: Block[];
  /** blocks - 1 entries, one per seam */
  modes: ('AMD' | 'J' | 'I' | 'F')[];
  /** optional (never null): the track to dance to */
  music?: Music;
};

export type TimeRange = {
  min: number;
  max: number;
};

export type Timings = {
  total_s: number;
  per_segment_s: number[];
};

export type TotalLimits = {
  max: number;
};

/** Each operation: `Paths[path][method]` is the type of its 2xx body; errors are `Problem`. */
export type Paths = {
  '/api/health': { get: Health };
  '/api/limits': { get: Limits };
  '/api/models': { get: ModelInfo };
  '/models/{version}/{name}': { get: unknown };
  '/api/clips': { post: ClipCreated };
  '/api/clips/{clip_id}': { get: Clip };
  '/c/{clip_id}': { get: string };
  '/api/generate': { post: GeneratedClip };
  '/api/music/analyze': { post: MusicAnalysis };
};
