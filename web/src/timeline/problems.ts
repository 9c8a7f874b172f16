// What is wrong with a timeline, placed next to its cause: `core/validator.ts` checks the spec the
// timeline would send, and each violation's pointer says which field it belongs to. Nothing invalid
// is sent to a model or a server: `Generate` stays off while `problems.ok` is false.

import { LIMITS, type Limits } from '../core/limits';
import { validateSpec, type ItemCode, type Violation } from '../core/validator';
import { toSpec, type Timeline } from './timeline';

export type BlockField = 'prompt' | 'duration_s' | 'seed';

export interface TimelineProblems {
  readonly ok: boolean;
  /** Per block index, per field: the message to show beside it. */
  readonly blocks: readonly Partial<Record<BlockField, string>>[];
  /** Per seam index. */
  readonly seams: readonly (string | undefined)[];
  /** About the timeline as a whole (no blocks, too many, too long in total). */
  readonly timeline: string | null;
}

/** A sentence a user can act on, with the limit from limits.json. */
export function describe(code: ItemCode, limits: Limits = LIMITS): string {
  const d = limits.duration_s;
  switch (code) {
    case 'prompt_empty':
      return 'Write a prompt: describe the motion for this block.';
    case 'prompt_too_long':
      return `Shorten the prompt to at most ${limits.prompt.max_code_points} characters.`;
    case 'prompt_control_char':
      return 'Remove the tab, line break or other control character from the prompt.';
    case 'empty_timeline':
      return 'Add a prompt to start the timeline.';
    case 'too_many_blocks':
      return `A timeline holds at most ${limits.blocks.max} blocks: delete some.`;
    case 'duration_out_of_range':
      return `Choose a duration from ${d.min.toFixed(1)} to ${d.max.toFixed(1)} s.`;
    case 'duration_off_step':
      return `Durations go in steps of ${d.step} s.`;
    case 'seed_out_of_range':
      return `Seeds go from ${limits.seed.min} to ${limits.seed.max}.`;
    case 'unknown_mode':
      return `Choose a transition: ${limits.modes.join(', ')}.`;
    case 'total_too_long':
      return `The blocks add up to more than ${limits.total_motion_s.max} s: shorten or delete some.`;
    case 'invalid_motion':
      return 'The motion is not valid.';
    case 'invalid_music':
      return 'The track is not valid: upload it again.';
    case 'schema_violation':
      return 'This value has the wrong form.';
  }
}

const BLOCK_FIELD = /^\/blocks\/(\d+)\/(prompt|duration_s|seed)$/;
const SEAM = /^\/modes\/(\d+)$/;

/** Places each violation of `violations` (pointers into a spec of `nBlocks` blocks) by its cause. */
export function placeViolations(
  violations: readonly Violation[],
  nBlocks: number,
  limits: Limits = LIMITS,
): TimelineProblems {
  const blocks: Partial<Record<BlockField, string>>[] = Array.from({ length: nBlocks }, () => ({}));
  const seams: (string | undefined)[] = Array.from({ length: Math.max(nBlocks - 1, 0) }, () => undefined);
  const whole: string[] = [];
  for (const v of violations) {
    const field = BLOCK_FIELD.exec(v.pointer);
    const seam = SEAM.exec(v.pointer);
    if (field !== null && Number(field[1]) < nBlocks) {
      blocks[Number(field[1])][field[2] as BlockField] ??= describe(v.code, limits);
    } else if (seam !== null && Number(seam[1]) < seams.length) {
      seams[Number(seam[1])] ??= describe(v.code, limits);
    } else {
      const message = describe(v.code, limits);
      if (!whole.includes(message)) whole.push(message);
    }
  }
  return {
    ok: violations.length === 0,
    blocks,
    seams,
    timeline: whole.length > 0 ? whole.join(' ') : null,
  };
}

/** Every problem of `t` as a spec for `model`. */
export function timelineProblems(t: Timeline, model: string, limits: Limits = LIMITS): TimelineProblems {
  return placeViolations(validateSpec(toSpec(t, model), limits), t.blocks.length, limits);
}
