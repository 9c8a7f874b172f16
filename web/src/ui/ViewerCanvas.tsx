import { useEffect, useRef } from 'react';
import type { Skeleton } from '../core/skeleton';
import { Viewer } from '../viewer/Viewer';

interface Props {
  skeleton: Skeleton;
  /** Receives the viewer once it is mounted, and null when it goes. */
  onViewer: (viewer: Viewer | null) => void;
  /** Called instead when the view cannot start (no WebGL). */
  onError: (message: string) => void;
}

/** Mounts one `Viewer` into a div; everything per frame happens inside the viewer. */
export function ViewerCanvas({ skeleton, onViewer, onError }: Props) {
  const container = useRef<HTMLDivElement>(null);

  useEffect(() => {
    const element = container.current;
    if (element === null) return;
    let viewer: Viewer;
    try {
      viewer = new Viewer(element, skeleton);
    } catch (e) {
      onError(
        `The 3-D view could not start (is WebGL available?): ${e instanceof Error ? e.message : String(e)}`,
      );
      return;
    }
    onViewer(viewer);
    return () => {
      onViewer(null);
      viewer.dispose();
    };
  }, [skeleton, onViewer, onError]);

  return <div className="viewer" ref={container} />;
}
