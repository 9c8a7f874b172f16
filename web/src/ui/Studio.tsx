import { useEffect, useState } from 'react';
import { featuresToJoints } from '../core/features';
import type { StudioData } from '../io/takes';
import { installTestHook } from '../testHook';
import type { Viewer } from '../viewer/Viewer';
import { PlaybackControls } from './PlaybackControls';
import { TakePicker } from './TakePicker';
import { useKeyboardShortcuts } from './useKeyboardShortcuts';
import { ViewerCanvas } from './ViewerCanvas';

/** The loaded studio: the view, the take picker and the transport. */
export function Studio({ data }: { data: StudioData }) {
  const { skeleton, takes } = data;
  const [takeId, setTakeId] = useState(takes[0].id);
  const [viewer, setViewer] = useState<Viewer | null>(null);
  const [viewError, setViewError] = useState<string | null>(null);
  const take = takes.find((t) => t.id === takeId) ?? takes[0];

  // The motion goes straight from the features to the viewer; React only knows which take it is.
  useEffect(() => {
    viewer?.setMotion(featuresToJoints(take.features, take.nFrames, skeleton), take.nFrames, take.fps);
  }, [viewer, take, skeleton]);
  useEffect(() => (viewer === null ? undefined : installTestHook(viewer)), [viewer]);
  useKeyboardShortcuts(viewer?.playhead ?? null);

  return (
    <main className="studio">
      <section className="stage" aria-label="Viewer">
        <ViewerCanvas skeleton={skeleton} onViewer={setViewer} onError={setViewError} />
        {viewError !== null && (
          <p className="error" role="alert">
            {viewError}
          </p>
        )}
      </section>
      <section className="panel" aria-label="Playback">
        <TakePicker takes={takes} value={take.id} onChange={setTakeId} />
        <p className="caption" data-testid="caption">
          {take.caption}
        </p>
        <p className="source">
          Source: {take.source} · {take.nFrames} frames at {take.fps} fps
        </p>
        {viewer !== null && <PlaybackControls playhead={viewer.playhead} />}
        <p className="hint">
          <kbd>Space</kbd> play/pause · <kbd>←</kbd> <kbd>→</kbd> step one frame · drag the view to orbit
        </p>
      </section>
    </main>
  );
}
