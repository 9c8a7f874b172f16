import { useEffect, useState } from 'react';
import { createGenerator } from './gen/generator';
import { loadStudioData, type StudioData } from './io/takes';
import { GenerationSession } from './timeline/session';
import { restoreTimeline, TimelineStore } from './timeline/store';
import { Studio } from './ui/Studio';

type Loaded =
  | { state: 'loading' }
  | { state: 'failed'; message: string }
  | {
      state: 'ready';
      data: StudioData;
      store: TimelineStore;
      session: GenerationSession;
      startMessage: string | null;
    };

/** localStorage, or null where the browser refuses it (some private modes throw on access). */
function localStore(): Storage | null {
  try {
    return window.localStorage;
  } catch {
    return null;
  }
}

export function App() {
  const [loaded, setLoaded] = useState<Loaded>({ state: 'loading' });

  useEffect(() => {
    let live = true;
    let session: GenerationSession | null = null;
    loadStudioData(import.meta.env.BASE_URL).then(
      (data) => {
        if (!live) return;
        const storage = localStore();
        const restored = restoreTimeline(storage);
        const store = new TimelineStore(restored.timeline, storage);
        session = new GenerationSession(createGenerator());
        setLoaded({
          state: 'ready',
          data,
          store,
          session,
          startMessage: restored.ok ? null : restored.message,
        });
      },
      (error: unknown) =>
        live &&
        setLoaded({ state: 'failed', message: error instanceof Error ? error.message : String(error) }),
    );
    return () => {
      live = false;
      session?.dispose();
    };
  }, []);

  return (
    <div className="app">
      <header className="top">
        <h1>AMD Studio</h1>
      </header>
      {loaded.state === 'loading' && <p className="status">Loading takes…</p>}
      {loaded.state === 'failed' && (
        <p className="status error" role="alert">
          Could not load the takes: {loaded.message}
        </p>
      )}
      {loaded.state === 'ready' && (
        <Studio
          data={loaded.data}
          store={loaded.store}
          session={loaded.session}
          startMessage={loaded.startMessage}
        />
      )}
      <footer className="credits">
        Motion data:{' '}
        <a href="https://github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset">
          Bandai-Namco-Research-Motiondataset
        </a>{' '}
        (CC BY-NC 4.0) and the CMU Graphics Lab Motion Capture Database (
        <a href="http://mocap.cs.cmu.edu">mocap.cs.cmu.edu</a>)
      </footer>
    </div>
  );
}
