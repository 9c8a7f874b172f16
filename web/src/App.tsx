import { useEffect, useState } from 'react';
import { loadStudioData, type StudioData } from './io/takes';
import { Studio } from './ui/Studio';

type Loaded =
  { state: 'loading' } | { state: 'failed'; message: string } | { state: 'ready'; data: StudioData };

export function App() {
  const [loaded, setLoaded] = useState<Loaded>({ state: 'loading' });

  useEffect(() => {
    let live = true;
    loadStudioData(import.meta.env.BASE_URL).then(
      (data) => live && setLoaded({ state: 'ready', data }),
      (error: unknown) =>
        live &&
        setLoaded({ state: 'failed', message: error instanceof Error ? error.message : String(error) }),
    );
    return () => {
      live = false;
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
      {loaded.state === 'ready' && <Studio data={loaded.data} />}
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
