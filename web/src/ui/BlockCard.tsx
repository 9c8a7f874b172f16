import type { DragEvent, KeyboardEvent, ReactNode } from 'react';
import type { BlockField } from '../timeline/problems';
import type { Block } from '../timeline/timeline';
import { DurationField } from './DurationField';

export interface BlockActions {
  prompt: (index: number, text: string) => void;
  duration: (index: number, seconds: number) => void;
  useSuggestion: (index: number) => void;
  seed: (index: number, seed: number) => void;
  reroll: (index: number) => void;
  move: (from: number, to: number) => void;
  duplicate: (index: number) => void;
  remove: (index: number) => void;
}

interface Props {
  block: Block;
  index: number;
  count: number;
  canAdd: boolean;
  errors: Partial<Record<BlockField, string>>;
  /** 0..1 sampled, or null when no run covers this block. */
  progress: number | null;
  playing: boolean;
  actions: BlockActions;
  /** What the model makes of the prompt (PromptFeedback.tsx), shown under it; absent while there is none. */
  feedback?: ReactNode;
}

const DRAG_TYPE = 'application/x-amd-block';

/** One prompt block: prompt, duration, seed, and its place in the timeline (drag or buttons/keys). */
export function BlockCard({
  block,
  index,
  count,
  canAdd,
  errors,
  progress,
  playing,
  actions,
  feedback,
}: Props) {
  const n = index + 1;
  const promptId = `prompt-${block.id}`;
  const seedId = `seed-${block.id}`;

  const onDragStart = (e: DragEvent): void => {
    e.dataTransfer.setData(DRAG_TYPE, String(index));
    e.dataTransfer.effectAllowed = 'move';
  };
  const onDragOver = (e: DragEvent): void => {
    if (e.dataTransfer.types.includes(DRAG_TYPE)) e.preventDefault();
  };
  const onDrop = (e: DragEvent): void => {
    const from = Number(e.dataTransfer.getData(DRAG_TYPE));
    if (Number.isInteger(from)) {
      e.preventDefault();
      actions.move(from, index);
    }
  };
  // Alt+↑/↓ anywhere in the card moves it: the keyboard's drag.
  const onKeyDown = (e: KeyboardEvent): void => {
    if (!e.altKey || (e.key !== 'ArrowUp' && e.key !== 'ArrowDown')) return;
    e.preventDefault();
    actions.move(index, index + (e.key === 'ArrowUp' ? -1 : 1));
  };

  return (
    <li
      className={`block${playing ? ' playing' : ''}`}
      aria-label={`Block ${n}`}
      aria-current={playing ? 'true' : undefined}
      data-testid={`block-${n}`}
      onDragOver={onDragOver}
      onDrop={onDrop}
      onKeyDown={onKeyDown}
    >
      <div className="block-head">
        <span
          className="handle"
          draggable
          onDragStart={onDragStart}
          title="Drag to reorder (or Alt+↑/↓)"
          aria-hidden="true"
        >
          ⠿
        </span>
        <span className="block-title">Block {n}</span>
        <span className="block-tools">
          <button
            type="button"
            aria-label={`Move block ${n} up`}
            disabled={index === 0}
            onClick={() => actions.move(index, index - 1)}
          >
            ↑
          </button>
          <button
            type="button"
            aria-label={`Move block ${n} down`}
            disabled={index === count - 1}
            onClick={() => actions.move(index, index + 1)}
          >
            ↓
          </button>
          <button
            type="button"
            aria-label={`Duplicate block ${n}`}
            disabled={!canAdd}
            onClick={() => actions.duplicate(index)}
          >
            Duplicate
          </button>
          <button type="button" aria-label={`Delete block ${n}`} onClick={() => actions.remove(index)}>
            Delete
          </button>
        </span>
      </div>
      <div className="field">
        <label htmlFor={promptId}>Prompt {n}</label>
        <input
          id={promptId}
          type="text"
          value={block.prompt}
          placeholder="a person walks forward"
          aria-invalid={errors.prompt !== undefined}
          aria-describedby={errors.prompt !== undefined ? `${promptId}-error` : undefined}
          onChange={(e) => actions.prompt(index, e.currentTarget.value)}
        />
        {errors.prompt !== undefined && (
          <p className="error" id={`${promptId}-error`} role="alert">
            {errors.prompt}
          </p>
        )}
        {errors.prompt === undefined && feedback}
      </div>
      <DurationField
        block={block}
        index={index}
        error={errors.duration_s}
        onChange={(s) => actions.duration(index, s)}
        onUseSuggestion={() => actions.useSuggestion(index)}
      />
      <div className="field seed">
        <label htmlFor={seedId}>Seed {n}</label>
        <div className="row">
          <input
            id={seedId}
            type="number"
            inputMode="numeric"
            value={block.seed}
            aria-invalid={errors.seed !== undefined}
            onChange={(e) => {
              const v = e.currentTarget.valueAsNumber;
              if (Number.isFinite(v)) actions.seed(index, v);
            }}
          />
          <button type="button" aria-label={`Re-roll block ${n}`} onClick={() => actions.reroll(index)}>
            Re-roll
          </button>
        </div>
        {errors.seed !== undefined && (
          <p className="error" role="alert">
            {errors.seed}
          </p>
        )}
      </div>
      {progress !== null && (
        <progress className="block-progress" aria-label={`Block ${n} progress`} max={1} value={progress} />
      )}
    </li>
  );
}
