import { useEffect, useRef } from 'react';
import type { Playhead } from '../timeline/playhead';

interface Props {
  playhead: Playhead;
  segments: readonly { prompt: string; start: number; end: number }[];
  /** Frames of the whole timeline, including blocks still being generated. */
  totalFrames: number;
  playingBlock: number;
}

/**
 * The clip as a strip of its blocks under the view, the playing one highlighted, and a playhead that
 * the playhead's own subscription moves (a style change, no React render per frame). A visual aid: the
 * scrub slider is the accessible control.
 */
export function TimelineStrip({ playhead, segments, totalFrames, playingBlock }: Props) {
  const head = useRef<HTMLDivElement>(null);
  const total = Math.max(totalFrames, 1);

  useEffect(() => {
    const move = (): void => {
      if (head.current !== null) head.current.style.left = `${(100 * playhead.frame) / total}%`;
    };
    move();
    return playhead.subscribe(move);
  }, [playhead, total]);

  return (
    <div
      className="strip"
      aria-hidden="true"
      onClick={(e) => {
        const box = e.currentTarget.getBoundingClientRect();
        playhead.pause();
        playhead.seek(((e.clientX - box.left) / box.width) * total);
      }}
    >
      {segments.map((s, i) => (
        <div
          key={i}
          className={`strip-block${i === playingBlock ? ' playing' : ''}`}
          style={{ left: `${(100 * s.start) / total}%`, width: `${(100 * (s.end - s.start)) / total}%` }}
          title={s.prompt}
        >
          {i + 1}
        </div>
      ))}
      <div className="strip-head" ref={head} />
    </div>
  );
}
