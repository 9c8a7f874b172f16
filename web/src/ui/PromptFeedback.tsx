import type { Block } from '../timeline/timeline';
import type { Understanding } from '../vocab/vocabulary';
import { feedbackFor, type BlockFeedback } from './usePromptFeedback';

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
