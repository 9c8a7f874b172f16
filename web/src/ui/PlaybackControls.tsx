import { useSyncExternalStore } from 'react';
import { SPEED_MAX, SPEED_MIN, type Playhead } from '../timeline/playhead';

interface Props {
  playhead: Playhead;
}

const SPEEDS = [SPEED_MIN, 0.5, 1, 1.5, SPEED_MAX];

/** Play/Pause, a frame-accurate scrub bar, loop, speed and the frame/time readout. */
export function PlaybackControls({ playhead }: Props) {
  const { frame, nFrames, fps, playing, speed, loop } = useSyncExternalStore(
    playhead.subscribe,
    playhead.getSnapshot,
  );
  const last = Math.max(nFrames - 1, 0);
  const seconds = (frame / fps).toFixed(2);
  const total = (last / fps).toFixed(2);

  return (
    <div className="transport">
      <div className="transport-row">
        <button type="button" className="play" onClick={() => playhead.toggle()} disabled={nFrames < 2}>
          {playing ? 'Pause' : 'Play'}
        </button>
        <label htmlFor="scrub" className="inline">
          Scrub
        </label>
        <input
          id="scrub"
          className="scrub"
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
      <div className="transport-row">
        <label className="check">
          <input type="checkbox" checked={loop} onChange={(e) => playhead.setLoop(e.currentTarget.checked)} />{' '}
          Loop
        </label>
        <label className="inline">
          Speed{' '}
          <select value={speed} onChange={(e) => playhead.setSpeed(Number(e.currentTarget.value))}>
            {SPEEDS.map((s) => (
              <option key={s} value={s}>
                {s}×
              </option>
            ))}
          </select>
        </label>
        <output className="readout" htmlFor="scrub" data-testid="readout">
          Frame {frame} / {last} · {seconds} s / {total} s
        </output>
      </div>
    </div>
  );
}
