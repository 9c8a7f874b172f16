import { useSyncExternalStore } from 'react';
import type { Playhead } from '../timeline/playhead';

interface Props {
  playhead: Playhead;
}

/** Play/Pause, a frame-accurate scrub bar and the frame/time readout. */
export function PlaybackControls({ playhead }: Props) {
  const { frame, nFrames, fps, playing } = useSyncExternalStore(playhead.subscribe, playhead.getSnapshot);
  const last = Math.max(nFrames - 1, 0);
  const seconds = (frame / fps).toFixed(2);
  const total = (last / fps).toFixed(2);

  return (
    <div className="transport">
      <button type="button" className="play" onClick={() => playhead.toggle()} disabled={nFrames < 2}>
        {playing ? 'Pause' : 'Play'}
      </button>
      <div className="field scrub">
        <label htmlFor="scrub">Scrub</label>
        <input
          id="scrub"
          type="range"
          min={0}
          max={last}
          step={1}
          value={frame}
          aria-valuetext={`Frame ${frame}, ${seconds} seconds`}
          onChange={(e) => {
            playhead.pause();
            playhead.seek(Number(e.currentTarget.value));
          }}
        />
      </div>
      <output className="readout" htmlFor="scrub" data-testid="readout">
        Frame {frame} / {last} · {seconds} s / {total} s
      </output>
    </div>
  );
}
