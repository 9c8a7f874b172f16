// Test hook for the dance journey (e2e/tests/dance.spec.ts): `window.__amdMusic` reads the track's audio
// clock beside the playhead's, and the kinematic beats of the clip in the view, without scraping the
// DOM or the canvas. Read-only; the app never calls it.
import { kinematicBeats } from '../core/beats';
import type { Viewer } from '../viewer/Viewer';
import type { MediaLike } from './audioSync';

export interface AmdMusicTestHook {
  /** The track player's clock and state, or null when no audio is attached. */
  audio(): { time: number; paused: boolean; rate: number; preservesPitch: boolean } | null;
  /** The playhead's time in seconds (finer than its frame). */
  playheadSeconds(): number;
  /** Kinematic beats (core/beats.ts kinematicBeats, Bailando's calc_db) of the clip in the view, frames. */
  clipBeats(): number[];
}

declare global {
  interface Window {
    __amdMusic?: AmdMusicTestHook;
  }
}

/** Points the hook at the viewer and the track's player; returns a function that removes it. */
export function installMusicTestHook(viewer: Viewer, player: () => MediaLike | null): () => void {
  const hook: AmdMusicTestHook = {
    audio: () => {
      const el = player();
      return el === null
        ? null
        : {
            time: el.currentTime,
            paused: el.paused,
            rate: el.playbackRate,
            preservesPitch: el.preservesPitch,
          };
    },
    playheadSeconds: () => viewer.playhead.seconds,
    clipBeats: () => Array.from(kinematicBeats(viewer.clipJoints(), viewer.playhead.nFrames)),
  };
  window.__amdMusic = hook;
  return () => {
    if (window.__amdMusic === hook) delete window.__amdMusic;
  };
}
