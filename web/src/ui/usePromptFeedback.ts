import { useCallback, useState } from 'react';
import type { GenerationSession } from '../timeline/session';
import type { Block, Timeline } from '../timeline/timeline';
import type { Understanding } from '../vocab/vocabulary';
import { useAskOnPause } from './useAskOnPause';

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
  const stale = useCallback((block: Block) => answers.get(block.id)?.prompt !== block.prompt, [answers]);
  const ask = useCallback(
    (id: number, prompt: string) => {
      const record = (understanding: Understanding | null): void =>
        setAnswers((old) => new Map(old).set(id, { prompt, understanding }));
      return session.understand(prompt).then(record, () => record(null));
    },
    [session],
  );
  useAskOnPause(timeline.blocks, ready, FEEDBACK_AFTER_MS, stale, ask);
  return answers;
}

/** The understanding of this block's present prompt, or null (none yet, stale, invalid or failed). */
export function feedbackFor(answers: ReadonlyMap<number, BlockFeedback>, block: Block): Understanding | null {
  const a = answers.get(block.id);
  return a !== undefined && a.prompt === block.prompt ? a.understanding : null;
}
