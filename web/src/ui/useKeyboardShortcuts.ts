import { useEffect } from 'react';
import type { Playhead } from '../timeline/playhead';
import type { TimelineStore } from '../timeline/store';

// Space plays/pauses, ←/→ step one frame, Ctrl+Z / Ctrl+Shift+Z (or Ctrl+Y) undo and redo timeline
// edits, anywhere on the page except where the focused control already gives those keys a meaning
// (a button activates on space, a select or a slider moves on arrows, a text field types and has its
// own undo).
function ownsKey(target: EventTarget | null, key: string): boolean {
  if (!(target instanceof HTMLElement)) return false;
  if (target.isContentEditable || target instanceof HTMLTextAreaElement) return true;
  if (target instanceof HTMLSelectElement) return true;
  if (target instanceof HTMLInputElement) return target.type !== 'range' || key !== ' ';
  if (target instanceof HTMLButtonElement) return key === ' ';
  return false;
}

function isTextField(target: EventTarget | null): boolean {
  return (
    target instanceof HTMLTextAreaElement ||
    (target instanceof HTMLInputElement &&
      target.type !== 'range' &&
      target.type !== 'checkbox' &&
      target.type !== 'radio')
  );
}

export function useKeyboardShortcuts(playhead: Playhead | null, store: TimelineStore): void {
  useEffect(() => {
    const onKeyDown = (event: KeyboardEvent): void => {
      const mod = event.ctrlKey || event.metaKey;
      if (mod && !event.altKey && !isTextField(event.target)) {
        const key = event.key.toLowerCase();
        if (key === 'z' && !event.shiftKey) store.undo();
        else if ((key === 'z' && event.shiftKey) || key === 'y') store.redo();
        else return;
        event.preventDefault();
        return;
      }
      if (playhead === null || event.altKey || mod || ownsKey(event.target, event.key)) return;
      if (event.key === ' ') playhead.toggle();
      else if (event.key === 'ArrowRight') playhead.step(1);
      else if (event.key === 'ArrowLeft') playhead.step(-1);
      else return;
      event.preventDefault();
    };
    document.addEventListener('keydown', onKeyDown);
    return () => document.removeEventListener('keydown', onKeyDown);
  }, [playhead, store]);
}
