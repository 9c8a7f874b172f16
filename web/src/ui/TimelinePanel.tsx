import { Fragment, type ReactNode } from 'react';
import type { TimelineProblems } from '../timeline/problems';
import type { SeamReadout, SeamReference } from '../timeline/seamMetrics';
import type { Block, Timeline } from '../timeline/timeline';
import { BlockCard, type BlockActions } from './BlockCard';
import { SeamControl } from './SeamControl';

interface Props {
  timeline: Timeline;
  problems: TimelineProblems;
  canAdd: boolean;
  canUndo: boolean;
  canRedo: boolean;
  /** Per block while a run covers it, else null. */
  progress: readonly number[] | null;
  playingBlock: number;
  readouts: readonly SeamReadout[] | null;
  reference: SeamReference;
  /** Prompt feedback under each block's prompt (issue 8). */
  feedback?: (block: Block, index: number) => ReactNode;
  actions: BlockActions & {
    add: () => void;
    mode: (seam: number, mode: string) => void;
    undo: () => void;
    redo: () => void;
  };
}

/** The prompt blocks in order with a transition between each pair, and the timeline's own tools. */
export function TimelinePanel(props: Props) {
  const { timeline, problems, progress, actions } = props;
  const n = timeline.blocks.length;
  return (
    <section className="timeline" aria-label="Timeline">
      <div className="timeline-tools">
        <button type="button" onClick={actions.add} disabled={!props.canAdd}>
          Add prompt
        </button>
        <button type="button" onClick={actions.undo} disabled={!props.canUndo} aria-keyshortcuts="Control+Z">
          Undo
        </button>
        <button
          type="button"
          onClick={actions.redo}
          disabled={!props.canRedo}
          aria-keyshortcuts="Control+Shift+Z"
        >
          Redo
        </button>
      </div>
      {problems.timeline !== null && (
        <p className="error" role="alert" data-testid="timeline-error">
          {problems.timeline}
        </p>
      )}
      <ol className="blocks">
        {timeline.blocks.map((block, i) => (
          <Fragment key={block.id}>
            {i > 0 && (
              <SeamControl
                seam={i - 1}
                mode={timeline.modes[i - 1]}
                error={problems.seams[i - 1]}
                readout={props.readouts?.[i - 1] ?? null}
                reference={props.reference}
                onChange={(m) => actions.mode(i - 1, m)}
              />
            )}
            <BlockCard
              block={block}
              index={i}
              count={n}
              canAdd={props.canAdd}
              errors={problems.blocks[i]}
              progress={progress?.[i] ?? null}
              playing={props.playingBlock === i}
              actions={actions}
              feedback={props.feedback?.(block, i)}
            />
          </Fragment>
        ))}
      </ol>
    </section>
  );
}
