import { addBlock, EMPTY_TIMELINE, randomSeed, type Timeline } from '../timeline/timeline';
import type { ReadyTimeline } from '../vocab/ready';

/** A timeline of one block per prompt, default transitions, random seeds (durations from the network). */
export function timelineOf(ready: ReadyTimeline, random: () => number = Math.random): Timeline {
  return ready.prompts.reduce<Timeline>(
    (t, prompt) => addBlock(t, { prompt, seed: randomSeed(random) }),
    EMPTY_TIMELINE,
  );
}

interface Props {
  ready: readonly ReadyTimeline[];
  /** Fills the (empty) timeline: one undo step. */
  onPick: (t: Timeline) => void;
}

/** For an empty timeline: a few ready ones that show what the model does well, each one click. */
export function Suggestions({ ready, onPick }: Props) {
  if (ready.length === 0) return null;
  return (
    <section className="ready" aria-label="Ready timelines">
      <h3>Start from a ready timeline</h3>
      <ul>
        {ready.map((r) => (
          <li key={r.title}>
            <button type="button" onClick={() => onPick(timelineOf(r))}>
              {r.title}
            </button>
            <span className="note"> {r.prompts.join(' → ')}</span>
          </li>
        ))}
      </ul>
    </section>
  );
}
