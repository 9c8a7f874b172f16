// Test hook for the Playwright journeys (e2e/): `window.__amd` reads the playback state without
// scraping the DOM or the canvas. Read-only; the app never calls it.
import type { Viewer } from './viewer/Viewer';

export interface AmdTestHook {
  /** The frame on screen, 0-based. */
  frame(): number;
  playing(): boolean;
  /** The current frame's joints: 22 × 3 numbers (metres, Y up), as drawn. */
  joints(): number[];
  nFrames(): number;
}

declare global {
  interface Window {
    __amd?: AmdTestHook;
  }
}

/** Points the hook at `viewer`; returns a function that removes it. */
export function installTestHook(viewer: Viewer): () => void {
  const hook: AmdTestHook = {
    frame: () => viewer.playhead.frame,
    playing: () => viewer.playhead.playing,
    joints: () => Array.from(viewer.currentPose()),
    nFrames: () => viewer.playhead.nFrames,
  };
  window.__amd = hook;
  return () => {
    if (window.__amd === hook) delete window.__amd;
  };
}
