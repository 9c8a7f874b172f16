import { useEffect, useRef } from 'react';
import { LIMITS } from '../core/limits';
import { promptCode } from '../core/validator';
import type { GenerationSession } from '../timeline/session';
import type { TimelineStore } from '../timeline/store';
import { applySuggestion, type Timeline } from '../timeline/timeline';

// Asks the duration network about a prompt once the user stops typing for this long.
const SUGGEST_AFTER_MS = 350;

/**
 * Keeps each block's duration suggestion in step with its prompt: a valid prompt whose suggestion is
 * missing or stale is sent to the duration network (debounced), and the answer is recorded without an
 * undo step. Only valid prompts are sent: nothing invalid reaches the model.
 */
export function useDurationSuggestions(
  timeline: Timeline,
  store: TimelineStore,
  session: GenerationSession,
  ready: boolean,
): void {
  const pending = useRef(new Map<number, { prompt: string; timer: number }>());

  useEffect(() => {
    if (!ready) return;
    const timers = pending.current;
    for (const block of timeline.blocks) {
      const { id, prompt } = block;
      const wanted = promptCode(prompt, LIMITS) === null && block.suggestion?.prompt !== prompt;
      const queued = timers.get(id);
      if (queued !== undefined && (!wanted || queued.prompt !== prompt)) {
        window.clearTimeout(queued.timer);
        timers.delete(id);
      }
      if (!wanted || timers.has(id)) continue;
      const timer = window.setTimeout(() => {
        session.suggestDuration(prompt).then(
          (s) => {
            timers.delete(id);
            store.amend((t) => applySuggestion(t, id, { prompt, seconds: s.seconds, probs: s.probs }));
          },
          () => {
            // No suggestion (model busy or gone): the block keeps its duration, which the user can set.
            timers.delete(id);
          },
        );
      }, SUGGEST_AFTER_MS);
      timers.set(id, { prompt, timer });
    }
  }, [timeline, store, session, ready]);

  useEffect(() => {
    const timers = pending.current;
    return () => {
      for (const { timer } of timers.values()) window.clearTimeout(timer);
      timers.clear();
    };
  }, []);
}
