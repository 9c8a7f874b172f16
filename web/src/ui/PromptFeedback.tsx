import { useEffect, useRef, useState } from 'react';
import { LIMITS } from '../core/limits';
import { promptCode } from '../core/validator';
import type { GenerationSession } from '../timeline/session';
import type { Block, Timeline } from '../timeline/timeline';
import type { Understanding } from '../vocab/vocabulary';

// Feedback follows typing, but only once the user pauses this long: the encoder runs once per pause.
const FEEDBACK_AFTER_MS = 250;

/** What the worker answered for one block's prompt; understanding null: no answer (the encoder failed). */
export interface BlockFeedback {
  readonly prompt: string;
  readonly understanding: Understanding | null;
}

/**
 * What the model makes of each block's prompt, by block id, kept in step with the prompts: a valid prompt
 * is sent to the worker (debounced; all the work is there, never on the main thread), an invalid one gets
 * nothing (the validator's message is shown instead). An answer for an older prompt is never returned
 * as the answer for the new one: `feedbackFor` checks the prompt it was computed for.
 */
export function usePromptFeedback(
  timeline: Timeline,
  session: GenerationSession,
  ready: boolean,
): ReadonlyMap<number, BlockFeedback> {
  const [answers, setAnswers] = useState<ReadonlyMap<number, BlockFeedback>>(new Map());
  const pending = useRef(new Map<number, { prompt: string; timer: number }>());

  useEffect(() => {
    if (!ready) return;
    const timers = pending.current;
    for (const { id, prompt } of timeline.blocks) {
      const wanted = promptCode(prompt, LIMITS) === null && answers.get(id)?.prompt !== prompt;
      const queued = timers.get(id);
      if (queued !== undefined && (!wanted || queued.prompt !== prompt)) {
        window.clearTimeout(queued.timer);
        timers.delete(id);
      }
      if (!wanted || timers.has(id)) continue;
      const record = (understanding: Understanding | null): void => {
        if (timers.get(id)?.prompt === prompt) timers.delete(id);
        setAnswers((old) => new Map(old).set(id, { prompt, understanding }));
      };
      const timer = window.setTimeout(() => {
        session.understand(prompt).then(record, () => record(null));
      }, FEEDBACK_AFTER_MS);
      timers.set(id, { prompt, timer });
    }
  }, [timeline, session, ready, answers]);

  useEffect(() => {
    const timers = pending.current;
    return () => {
      for (const { timer } of timers.values()) window.clearTimeout(timer);
      timers.clear();
    };
  }, []);

  return answers;
}

/** The understanding of this block's present prompt, or null (none yet, stale, invalid or failed). */
export function feedbackFor(answers: ReadonlyMap<number, BlockFeedback>, block: Block): Understanding | null {
  const a = answers.get(block.id);
  return a !== undefined && a.prompt === block.prompt ? a.understanding : null;
}

const BADGE_TEXT = {
  known: 'the model knows this',
  unsure: 'the model may not know this',
  unknown: 'the model does not know this',
} as const;

interface Props {
  /** 1-based block number, for the labels. */
  n: number;
  prompt: string;
  understanding: Understanding;
  /** Replaces the block's prompt with a suggested caption (one undo step). */
  onPick: (caption: string) => void;
}

/** The badge, the likely content and style, and the nearest training captions as one-click suggestions. */
export function PromptFeedback({ n, prompt, understanding: u, onPick }: Props) {
  const closest = u.nearest.at(0);
  const suggestions = u.nearest.filter((x) => x.caption !== prompt);
  return (
    <div className={`feedback feedback-${u.badge}`} data-testid={`feedback-${n}`}>
      <p className="feedback-line">
        <span
          className={`badge badge-${u.badge}`}
          data-testid="badge"
          title={`${BADGE_TEXT[u.badge]} (similarity ${u.similarity.toFixed(2)} to the closest training caption)`}
        >
          {u.badge}
        </span>{' '}
        <span className="feedback-means">
          likely {u.content.replaceAll('-', ' ')}, {u.style}
        </span>
      </p>
      {u.badge === 'unknown' && closest !== undefined && (
        <p className="feedback-closest" data-testid="closest">
          closest: {closest.caption} — the model will probably do that instead.
        </p>
      )}
      {suggestions.length > 0 && (
        <div className="suggestions" role="group" aria-label={`Suggestions for prompt ${n}`}>
          {suggestions.map((s) => (
            <button
              key={s.caption}
              type="button"
              className="suggestion"
              title={`similarity ${s.similarity.toFixed(2)}`}
              onClick={() => onPick(s.caption)}
            >
              {s.caption}
            </button>
          ))}
        </div>
      )}
    </div>
  );
}

/** The feedback under block `index`'s prompt, or nothing while there is no answer for its present prompt. */
export function blockFeedback(
  answers: ReadonlyMap<number, BlockFeedback>,
  block: Block,
  index: number,
  onPick: (caption: string) => void,
) {
  const u = feedbackFor(answers, block);
  return u === null ? null : (
    <PromptFeedback n={index + 1} prompt={block.prompt} understanding={u} onPick={onPick} />
  );
}
