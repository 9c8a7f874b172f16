import { LIMITS } from '../core/limits';
import type { Block } from '../timeline/timeline';

interface Props {
  block: Block;
  index: number;
  error: string | undefined;
  onChange: (seconds: number) => void;
  onUseSuggestion: () => void;
}

/**
 * The block's duration as a slider on the limits' grid, drawn over the duration network's
 * distribution (one bar per duration class), with the suggestion marked.
 */
export function DurationField({ block, index, error, onChange, onUseSuggestion }: Props) {
  const { min, max, step } = LIMITS.duration_s;
  const id = `duration-${block.id}`;
  const probs = block.suggestion?.prompt === block.prompt ? block.suggestion.probs : null;
  const peak = probs === null ? 0 : Math.max(...probs, 0);
  const suggested = probs !== null && block.suggestion !== null ? block.suggestion.seconds : null;
  const following = suggested !== null && !block.durationSet;
  return (
    <div className="field duration">
      <label htmlFor={id}>Duration {index + 1}</label>
      <div className="duration-track">
        {probs !== null && peak > 0 && (
          <svg
            className="band"
            viewBox={`0 0 ${probs.length} 1`}
            preserveAspectRatio="none"
            aria-hidden="true"
          >
            {probs.map((p, c) => (
              <rect key={c} x={c + 0.1} width={0.8} y={1 - p / peak} height={p / peak} />
            ))}
          </svg>
        )}
        <input
          id={id}
          type="range"
          min={min}
          max={max}
          step={step}
          value={block.durationS}
          aria-invalid={error !== undefined}
          aria-describedby={`${id}-readout`}
          aria-valuetext={`${block.durationS.toFixed(1)} seconds`}
          onChange={(e) => onChange(e.currentTarget.valueAsNumber)}
        />
      </div>
      <p className="duration-readout" id={`${id}-readout`} data-testid={`duration-readout-${index + 1}`}>
        {block.durationS.toFixed(1)} s{following && ' (suggested)'}
        {suggested !== null && block.durationSet && (
          <>
            {' '}
            · suggested {suggested.toFixed(1)} s{' '}
            <button type="button" className="link" onClick={onUseSuggestion}>
              Use suggestion
            </button>
          </>
        )}
      </p>
      {error !== undefined && (
        <p className="error" role="alert">
          {error}
        </p>
      )}
    </div>
  );
}
