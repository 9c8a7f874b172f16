import { useEffect } from 'react';
import type { Playhead } from '../timeline/playhead';

// Space plays/pauses, ←/→ step one frame, anywhere on the page except where the focused control
// already gives those keys a meaning (a button activates on space, a select or the scrub bar moves
// on arrows, a text field types).
function ownsKey(target: EventTarget | null, key: string): boolean {
  if (!(target instanceof HTMLElement)) return false;
  if (target.isContentEditable || target instanceof HTMLTextAreaElement) return true;
  if (target instanceof HTMLSelectElement) return true;
  if (target instanceof HTMLInputElement) return target.type !== 'range' || key !== ' ';
  if (target instanceof HTMLButtonElement) return key === ' ';
  return false;
}

export function useKeyboardShortcuts(playhead: Playhead | null): void {
  useEffect(() => {
    if (playhead === null) return;
    const onKeyDown = (event: KeyboardEvent): void => {
      if (event.altKey || event.ctrlKey || event.metaKey || ownsKey(event.target, event.key)) return;
      if (event.key === ' ') playhead.toggle();
      else if (event.key === 'ArrowRight') playhead.step(1);
      else if (event.key === 'ArrowLeft') playhead.step(-1);
      else return;
      event.preventDefault();
    };
    document.addEventListener('keydown', onKeyDown);
    return () => document.removeEventListener('keydown', onKeyDown);
  }, [playhead]);
}
