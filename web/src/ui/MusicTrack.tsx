import { useEffect, useRef, useState } from 'react';
import { LIMITS } from '../core/limits';
import { AudioSync, PRESERVES_PITCH } from '../music/audioSync';
import { audioContext, BufferPlayer } from '../music/trackPlayer';
import { hasBeat, type Track } from '../music/track';
import type { Playhead } from '../timeline/playhead';
import './MusicTrack.css';

interface Props {
  track: Track | null;
  busy: boolean;
  /** The inline message next to the upload (a refusal, or what the user must do next). */
  message: string | null;
  /** Block durations of the timeline, seconds: the lane's time axis is theirs. */
  blocks: readonly number[];
  playhead: Playhead | null;
  /** The view shows the generated clip: the audio plays along (else it stays silent). */
  active: boolean;
  /** The card's dance styles, most minutes first (may be empty: a model without dance captions). */
  styles: readonly string[];
  onUpload: (file: File) => void;
  onTempo: (bpm: number) => void;
  onDance: (styles: readonly string[]) => void;
  onRemove: () => void;
  /** The player of the attached audio, or null (the test hook reads its clock). */
  onPlayer?: (player: BufferPlayer | null) => void;
}

const ALL_STYLES = '*';

function percent(t: number, axis: number): string {
  return `${(100 * t) / axis}%`;
}

/** The lane's playhead, moved by the playhead's own subscription (no React render per frame). */
function LaneHead({ playhead, axis }: { playhead: Playhead; axis: number }) {
  const head = useRef<HTMLDivElement>(null);
  useEffect(() => {
    const move = (): void => {
      if (head.current !== null) head.current.style.left = percent(playhead.frame / playhead.fps, axis);
    };
    move();
    return playhead.subscribe(move);
  }, [playhead, axis]);
  return <div className="music-head" ref={head} />;
}

/**
 * "Upload music" and the track under the timeline: its beats and bar lines on the timeline's time axis
 * (the blocks drawn behind them), the audio that plays in sync with the skeleton, the tempo field for a
 * track without a beat, and "Dance to music".
 */
export function MusicTrack(props: Props) {
  const { track, playhead, active } = props;
  const input = useRef<HTMLInputElement>(null);
  const sync = useRef<AudioSync | null>(null);
  const [style, setStyle] = useState<string>('');
  const [tempo, setTempo] = useState<string>('');
  const buffer = track?.audio ?? null;
  const { onPlayer } = props;

  useEffect(() => {
    if (playhead === null || buffer === null) return;
    const player = new BufferPlayer(audioContext(), buffer);
    const s = new AudioSync(playhead, player);
    sync.current = s;
    onPlayer?.(player);
    return () => {
      s.dispose();
      sync.current = null;
      onPlayer?.(null);
    };
  }, [playhead, buffer, onPlayer]);
  useEffect(() => sync.current?.setActive(active), [active, buffer, playhead]);

  const chosen = style === '' ? (props.styles[0] ?? '') : style;
  const danceStyles = chosen === ALL_STYLES ? props.styles : [chosen];
  const timelineS = props.blocks.reduce((a, b) => a + b, 0);
  const trackS = Math.min(track?.analysis.durationS ?? 0, LIMITS.total_motion_s.max);
  const axis = Math.max(timelineS > 0 ? timelineS : trackS, 1e-3);
  const a = track?.analysis ?? null;
  const beats = a === null ? [] : a.beatsS.filter((t) => t <= axis);
  const bars = a === null ? [] : a.downbeatsS.filter((t) => t <= axis);
  const { min, max } = LIMITS.music.tempo_bpm;
  const starts = props.blocks.map((_, i) => props.blocks.slice(0, i).reduce((x, y) => x + y, 0));

  return (
    <section className="music" aria-label="Music">
      <div className="row wrap">
        <button type="button" onClick={() => input.current?.click()} disabled={props.busy}>
          Upload music
        </button>
        <input
          ref={input}
          className="music-file"
          type="file"
          accept="audio/*,.wav,.flac,.ogg,.mp3"
          aria-label="Music file"
          onChange={(e) => {
            const file = e.currentTarget.files?.[0];
            e.currentTarget.value = '';
            if (file !== undefined) props.onUpload(file);
          }}
        />
        {props.busy && <span className="hint">Analysing the track…</span>}
        {track !== null && (
          <button type="button" className="link" onClick={props.onRemove}>
            Remove music
          </button>
        )}
      </div>
      {props.message !== null && (
        <p className="error" role="alert" data-testid="music-message">
          {props.message}
        </p>
      )}
      {track !== null && a !== null && (
        <>
          <p className="hint" data-testid="music-summary">
            {a.title !== '' ? `${a.title}: ` : ''}
            {a.tempoBpm !== null ? `${a.tempoBpm.toFixed(1)} BPM, ` : ''}
            {a.beatsS.length} beats, {a.downbeatsS.length} bars
            {a.by === 'page' ? ' (estimated in the page: no server answered)' : ''}
            {track.tempoGiven !== null ? ' (an even grid at your tempo)' : ''}.
            {track.audio === null
              ? ''
              : PRESERVES_PITCH
                ? ' Speed changes keep the pitch.'
                : ' Speed changes change the pitch too.'}
          </p>
          <div
            className="music-lane"
            data-testid="music-lane"
            role="img"
            aria-label={`Beats and bar lines over ${axis.toFixed(1)} s of the timeline`}
          >
            {props.blocks.map((d, i) => (
              <div
                key={i}
                className="music-block"
                style={{ left: percent(starts[i], axis), width: percent(d, axis) }}
              />
            ))}
            {beats.map((t, i) => (
              <div key={`b${i}`} className="music-beat" style={{ left: percent(t, axis) }} />
            ))}
            {bars.map((t, i) => (
              <div key={`d${i}`} className="music-bar" style={{ left: percent(t, axis) }} />
            ))}
            {playhead !== null && active && <LaneHead playhead={playhead} axis={axis} />}
          </div>
          {!hasBeat(a) || track.tempoGiven !== null ? (
            <form
              className="row wrap"
              onSubmit={(e) => {
                e.preventDefault();
                props.onTempo(Number(tempo));
              }}
            >
              <label className="inline">
                Tempo (BPM){' '}
                <input
                  type="number"
                  min={min}
                  max={max}
                  step="any"
                  value={tempo}
                  onChange={(e) => setTempo(e.currentTarget.value)}
                />
              </label>
              <button type="submit">Use this tempo</button>
            </form>
          ) : null}
          <div className="row wrap">
            {props.styles.length > 0 && (
              <label className="inline">
                Dance style{' '}
                <select value={chosen} onChange={(e) => setStyle(e.currentTarget.value)}>
                  {props.styles.map((s) => (
                    <option key={s} value={s}>
                      {s}
                    </option>
                  ))}
                  {props.styles.length > 1 && <option value={ALL_STYLES}>each style in turn</option>}
                </select>
              </label>
            )}
            <button
              type="button"
              className="primary"
              disabled={track.music === null}
              onClick={() => props.onDance(danceStyles)}
            >
              Dance to music
            </button>
          </div>
        </>
      )}
    </section>
  );
}
