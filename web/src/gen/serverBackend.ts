// Server generation: POST /api/generate with the timeline spec; the answer is the Python reference's
// clip (amd.generate.generate_clip: fps, joints [T][22][3], features [T][263], segments, spec, timings),
// turned into the same GeneratedClip as the browser's. Errors are RFC 9457 problem+json with a stable
// `code` (RELIABILITY.md section 3).
import {
  GenerationError,
  type GenerateOptions,
  type GeneratedClip,
  type GenErrorCode,
  type TimelineSpec,
} from './types';

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

/** [T][k] nested numbers -> a flat Float32Array of T × k, refusing any other shape. */
function flatten(rows: unknown, per: readonly number[], what: string): Float32Array {
  const fail = (): never => {
    throw new GenerationError('server_failed', `the server's clip has malformed ${what}`, 'server');
  };
  if (!Array.isArray(rows)) return fail();
  const size = per.reduce((a, b) => a * b, 1);
  const out = new Float32Array(rows.length * size);
  let at = 0;
  const walk = (v: unknown, depth: number): void => {
    if (depth === per.length) {
      if (typeof v !== 'number') fail();
      out[at++] = v as number;
      return;
    }
    if (!Array.isArray(v) || v.length !== per[depth]) fail();
    for (const x of v as unknown[]) walk(x, depth + 1);
  };
  for (const r of rows as unknown[]) walk(r, 0);
  return out;
}

/** The server's clip as a GeneratedClip (timing filled in by the caller's clock). */
export function parseServerClip(data: unknown, spec: TimelineSpec, wallS: number): GeneratedClip {
  if (!isRecord(data))
    throw new GenerationError('server_failed', 'the server answered something other than a clip', 'server');
  const { fps, joints, features, segments, timings } = data;
  if (typeof fps !== 'number' || !Array.isArray(joints) || !Array.isArray(segments)) {
    throw new GenerationError('server_failed', 'the server clip lacks fps, joints or segments', 'server');
  }
  const frames = joints.length;
  const j = flatten(joints, [22, 3], 'joints');
  const f = Array.isArray(features) ? flatten(features, [263], 'features') : new Float32Array(frames * 263);
  const segs = segments.map((s: unknown) => {
    if (
      !isRecord(s) ||
      typeof s['prompt'] !== 'string' ||
      typeof s['start'] !== 'number' ||
      typeof s['end'] !== 'number'
    ) {
      throw new GenerationError('server_failed', 'the server clip has malformed segments', 'server');
    }
    return { prompt: s['prompt'], start: s['start'], end: s['end'] };
  });
  const t = isRecord(timings) ? timings : {};
  const perSegment = Array.isArray(t['per_segment_s'])
    ? t['per_segment_s'].filter((x): x is number => typeof x === 'number')
    : [];
  const threads = typeof t['threads'] === 'number' ? t['threads'] : 1;
  return {
    fps,
    frames,
    joints: j,
    features: f,
    segments: segs,
    spec,
    timing: { motionS: frames / fps, wallS, backend: 'server', threads, perSegmentS: perSegment },
  };
}

const CODE_OF: Readonly<Record<string, GenErrorCode>> = {
  validation_failed: 'invalid_spec',
  model_mismatch: 'model_mismatch',
  j_too_long: 'j_too_long',
  invalid_spec: 'invalid_spec',
};

async function problem(response: Response): Promise<GenerationError> {
  let code = '';
  let detail = `the server answered ${response.status}`;
  try {
    const body: unknown = await response.json();
    if (isRecord(body)) {
      if (typeof body['code'] === 'string') code = body['code'];
      const text = typeof body['detail'] === 'string' ? body['detail'] : body['title'];
      if (typeof text === 'string') detail = `${detail}: ${text}`;
    }
  } catch {
    // not problem+json (a proxy's page): the status says enough
  }
  return new GenerationError(CODE_OF[code] ?? 'server_failed', detail, 'server');
}

export async function generateOnServer(
  base: string,
  spec: TimelineSpec,
  options: GenerateOptions,
  signal: AbortSignal,
): Promise<GeneratedClip> {
  if (options.prevFeatures !== undefined) {
    throw new GenerationError(
      'server_failed',
      'the server does not take an imported previous motion; generate in the browser to continue it',
      'server',
    );
  }
  const t0 = performance.now();
  let response: Response;
  try {
    response = await fetch(new URL('api/generate', base).href, {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify(spec),
      signal,
    });
  } catch (e) {
    if (signal.aborted) throw new GenerationError('cancelled', 'generation cancelled', 'server');
    throw new GenerationError('server_failed', `the server cannot be reached (${String(e)})`, 'server');
  }
  if (!response.ok) throw await problem(response);
  let data: unknown;
  try {
    data = await response.json();
  } catch (e) {
    if (signal.aborted) throw new GenerationError('cancelled', 'generation cancelled', 'server');
    throw new GenerationError('server_failed', `the server's answer is not JSON (${String(e)})`, 'server');
  }
  const clip = parseServerClip(data, spec, (performance.now() - t0) / 1000);
  // No streaming from the server: the whole clip is one segment event, so the UI has one code path.
  options.onSegment?.({
    blocks: [0, spec.blocks.length - 1],
    clip: {
      fps: clip.fps,
      frames: clip.frames,
      joints: clip.joints,
      features: clip.features,
      segments: clip.segments,
    },
    finalFrames: clip.frames,
  });
  return clip;
}
