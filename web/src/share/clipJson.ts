// A clip as plain JSON: the "Export JSON" file, and the body of POST /api/clips (short links).

import { LIMITS, type Limits } from '../core/limits';
import { validateClip } from '../core/validator';
import type { Clip, TimelineSpec } from '../gen/types';

const JOINT_VALUES = 3;

/** frames × joints × 3 nested arrays from a flat array, each value through `round`. */
function nest(
  flat: ArrayLike<number>,
  frames: number,
  width: number,
  inner: number,
  round: (v: number) => number,
): number[][][] {
  const out: number[][][] = [];
  for (let t = 0; t < frames; t++) {
    const frame: number[][] = [];
    for (let j = 0; j < width; j++) {
      const at = (t * width + j) * inner;
      const v: number[] = [];
      for (let k = 0; k < inner; k++) v.push(round(flat[at + k]));
      frame.push(v);
    }
    out.push(frame);
  }
  return out;
}

/** The beat times of a spec's track, in seconds and in clip frames; null without music. */
function beatTimes(spec: TimelineSpec, fps: number): Record<string, unknown> | null {
  const music = spec.music;
  if (music === undefined) return null;
  const frame = (t: number): number => Math.round(t * fps);
  return {
    tempo_bpm: music.tempo_bpm,
    beats_s: music.beats,
    downbeats_s: music.downbeats,
    beat_frames: music.beats.map(frame),
    downbeat_frames: music.downbeats.map(frame),
  };
}

/**
 * The "Export JSON" document: the spec, the joints (frames × 22 × 3, metres) and the features (frames ×
 * 263); for a dance to music, also the track's beat times (`beats`; the spec's music holds them too).
 */
export function clipToJson(clip: Clip, spec: TimelineSpec): string {
  const nJoints = clip.joints.length / (clip.frames * JOINT_VALUES);
  const nFeatures = clip.frames > 0 ? clip.features.length / clip.frames : 0;
  const same = (v: number): number => v;
  const beats = beatTimes(spec, clip.fps);
  return JSON.stringify({
    spec,
    fps: clip.fps,
    frames: clip.frames,
    segments: clip.segments,
    ...(beats !== null ? { beats } : {}),
    joints: nest(clip.joints, clip.frames, nJoints, JOINT_VALUES, same),
    features: nest(clip.features, clip.frames, 1, nFeatures, same).map((f) => f[0]),
  });
}

/** The body of POST /api/clips: the spec and the joints rounded to `motion.precision_m` (so 120 s fit the body limit). */
export function clipBody(clip: Clip, spec: TimelineSpec, limits: Limits = LIMITS): string {
  const perMetre = Math.round(1 / limits.motion.precision_m);
  const round = (v: number): number => Math.round(v * perMetre) / perMetre;
  const nJoints = clip.joints.length / (clip.frames * JOINT_VALUES);
  return JSON.stringify({
    spec,
    motion: { fps: clip.fps, joints: nest(clip.joints, clip.frames, nJoints, JOINT_VALUES, round) },
  });
}

export type StoredClip =
  | { readonly ok: true; readonly spec: TimelineSpec; readonly clip: Clip }
  | { readonly ok: false; readonly message: string };

/** A stored clip (GET /api/clips/<id>), checked like any input; never throws. */
export function readStoredClip(doc: unknown, limits: Limits = LIMITS): StoredClip {
  const violations = validateClip(doc, limits);
  if (violations.length > 0) {
    return {
      ok: false,
      message: `The stored clip is not valid: ${violations.map((v) => `${v.pointer} (${v.code})`).join(', ')}.`,
    };
  }
  const { spec, motion } = doc as { spec: TimelineSpec; motion: { fps: number; joints: number[][][] } };
  const frames = motion.joints.length;
  const joints = Float32Array.from(motion.joints.flat(2));
  const segments = [];
  let start = 0;
  for (const b of spec.blocks) {
    const end = Math.min(start + Math.round(b.duration_s * motion.fps), frames);
    segments.push({ prompt: b.prompt, start, end });
    start = end;
  }
  return {
    ok: true,
    spec,
    clip: { fps: motion.fps, frames, joints, features: new Float32Array(0), segments },
  };
}
