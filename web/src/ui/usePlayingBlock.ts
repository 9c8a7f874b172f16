import { useCallback, useSyncExternalStore } from 'react';
import type { Playhead } from '../timeline/playhead';

const noSubscription = (): (() => void) => () => undefined;

/**
 * The index of the block under the playhead (by its segments' [start, end) frames), or -1. The value
 * changes only at block boundaries, so React re-renders then, not on every frame.
 */
export function usePlayingBlock(
  playhead: Playhead | null,
  segments: readonly { start: number; end: number }[] | null,
): number {
  const subscribe = useCallback(
    (listener: () => void) => (playhead === null ? noSubscription() : playhead.subscribe(listener)),
    [playhead],
  );
  const read = (): number => {
    if (playhead === null || segments === null) return -1;
    const f = playhead.frame;
    return segments.findIndex((s) => f >= s.start && f < s.end);
  };
  return useSyncExternalStore(subscribe, read);
}
