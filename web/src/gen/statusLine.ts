import type { GenTiming } from './types';

/** The status line under the viewer: "24.6 s of motion in 0.84 s (browser, 2 threads)". */
export function statusLine(timing: GenTiming): string {
  const threads = `${timing.threads} thread${timing.threads === 1 ? '' : 's'}`;
  return `${timing.motionS.toFixed(1)} s of motion in ${timing.wallS.toFixed(2)} s (${timing.backend}, ${threads})`;
}
