import { useCallback } from 'react';
import type { GenerationSession } from '../timeline/session';
import type { TimelineStore } from '../timeline/store';
import { applySuggestion, type Block, type Timeline } from '../timeline/timeline';
import { useAskOnPause } from './useAskOnPause';

// Asks the duration network about a prompt once the user stops typing for this long.
const SUGGEST_AFTER_MS = 350;

const stale = (block: Block): boolean => block.suggestion?.prompt !== block.prompt;

/**
 * Keeps each block's duration suggestion in step with its prompt: a valid prompt whose suggestion is
 * missing or stale is sent to the duration network (debounced), and the answer is recorded without an
 * undo step.
 */
export function useDurationSuggestions(
  timeline: Timeline,
  store: TimelineStore,
  session: GenerationSession,
  ready: boolean,
): void {
  const ask = useCallback(
    (id: number, prompt: string) =>
      session.suggestDuration(prompt).then(
        (s) => store.amend((t) => applySuggestion(t, id, { prompt, seconds: s.seconds, probs: s.probs })),
        () => {
          // No suggestion (model busy or gone): the block keeps its duration, which the user can set.
        },
      ),
    [session, store],
  );
  useAskOnPause(timeline.blocks, ready, SUGGEST_AFTER_MS, stale, ask);
}
