// Test hook for the Playwright journeys (e2e/): `window.__amd` reads the playback and generation state
// without scraping the DOM or the canvas. Read-only; the app never calls it.
import type { Skeleton } from './core/skeleton';
import { poseJoints, solvePose } from './io/skeletonPose';
import type { SessionEvent, GenerationSession } from './timeline/session';
import type { TimelineStore } from './timeline/store';
import type { Viewer } from './viewer/Viewer';

export interface AmdTestHook {
  /** The frame on screen, 0-based. */
  frame(): number;
  playing(): boolean;
  /** The current frame's joints: 22 × 3 numbers (metres, Y up), as drawn. */
  joints(): number[];
  nFrames(): number;
  /** Every frame of the clip in the view: nFrames × 22 × 3 numbers. */
  clipJoints(): number[];
  /** The timeline as the store holds it (blocks and modes). */
  timeline(): unknown;
  generating(): boolean;
  /** When the view received each streamed segment and the finished clip (performance.now() ms). */
  events(): SessionEvent[];
  /** The playhead's state (playing, frame, nFrames) each time a segment arrived, before it was applied. */
  atSegments(): { playing: boolean; frame: number; nFrames: number }[];
  /**
   * The clip's joints as the exports can hold them: the pose solved on the skeleton file's bones
   * (io/skeletonPose), which a BVH or GLB of the clip must reproduce.
   */
  exportPose(): number[];
}

declare global {
  interface Window {
    __amd?: AmdTestHook;
  }
}

/** Points the hook at the studio's parts; returns a function that removes it. */
export function installTestHook(
  viewer: Viewer,
  store: TimelineStore,
  session: GenerationSession,
  skeleton: Skeleton,
): () => void {
  const atSegments: { playing: boolean; frame: number; nFrames: number }[] = [];
  const off = session.onClip((u) => {
    if (u.complete) return;
    const p = viewer.playhead;
    atSegments.push({ playing: p.playing, frame: p.frame, nFrames: p.nFrames });
  });
  const hook: AmdTestHook = {
    frame: () => viewer.playhead.frame,
    playing: () => viewer.playhead.playing,
    joints: () => Array.from(viewer.currentPose()),
    nFrames: () => viewer.playhead.nFrames,
    clipJoints: () => Array.from(viewer.clipJoints()),
    timeline: () => store.timeline,
    generating: () => session.getSnapshot().generating,
    events: () => [...session.events],
    atSegments: () => [...atSegments],
    exportPose: () => {
      const clip = session.getSnapshot().clip;
      return clip === null
        ? []
        : Array.from(poseJoints(solvePose(clip.joints, clip.frames, skeleton), skeleton));
    },
  };
  window.__amd = hook;
  return () => {
    off();
    if (window.__amd === hook) delete window.__amd;
  };
}
