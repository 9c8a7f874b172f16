import { useEffect, useRef } from 'react';
import { LIMITS } from '../core/limits';
import { promptCode } from '../core/validator';
import type { Block } from '../timeline/timeline';

/**
 * Asks the model about each block's prompt once the user pauses typing for `delayMs`: only a valid prompt
 * (nothing invalid reaches the model) whose answer `stale(block)` says is missing or old. A changed prompt
 * cancels the wait; a question in flight is not asked again. `ask` must settle without rejecting: the caller
 * records the answer, or its absence, itself.
 */
export function useAskOnPause(
  blocks: readonly Block[],
  ready: boolean,
  delayMs: number,
  stale: (block: Block) => boolean,
  ask: (id: number, prompt: string) => Promise<void>,
): void {
  const pending = useRef(new Map<number, { prompt: string; timer: number }>());

  useEffect(() => {
    if (!ready) return;
    const timers = pending.current;
    for (const block of blocks) {
      const { id, prompt } = block;
      const wanted = promptCode(prompt, LIMITS) === null && stale(block);
      const queued = timers.get(id);
      if (queued !== undefined && (!wanted || queued.prompt !== prompt)) {
        window.clearTimeout(queued.timer);
        timers.delete(id);
      }
      if (!wanted || timers.has(id)) continue;
      const timer = window.setTimeout(() => {
        void ask(id, prompt).finally(() => {
          if (timers.get(id)?.prompt === prompt) timers.delete(id);
        });
      }, delayMs);
      timers.set(id, { prompt, timer });
    }
  }, [blocks, ready, delayMs, stale, ask]);

  useEffect(() => {
    const timers = pending.current;
    return () => {
      for (const { timer } of timers.values()) window.clearTimeout(timer);
      timers.clear();
    };
  }, []);
}
