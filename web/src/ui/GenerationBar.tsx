import type { GenBackend } from '../gen/types';
import type { SessionSnapshot } from '../timeline/session';

interface Props {
  session: SessionSnapshot;
  /** Why Generate is off (invalid timeline), or null. */
  blocked: string | null;
  stale: boolean;
  onGenerate: () => void;
  onCancel: () => void;
  onRetryLoad: () => void;
  onBackend: (backend: GenBackend) => void;
  /** Switch to `backend` and generate there. */
  onUseOther: (backend: GenBackend) => void;
}

const BACKEND_NAMES: Readonly<Record<GenBackend, string>> = { browser: 'the browser', server: 'the server' };

/** Generate / Cancel, the backend switch, the model's load state, the status line and run errors. */
export function GenerationBar({
  session,
  blocked,
  stale,
  onGenerate,
  onCancel,
  onRetryLoad,
  onBackend,
  onUseOther,
}: Props) {
  const { model, generating, problem, status, backend } = session;
  const ready = model.state === 'ready';
  return (
    <section className="generation" aria-label="Generation">
      <div className="row">
        <button
          type="button"
          className="primary"
          onClick={onGenerate}
          disabled={!ready || generating || blocked !== null}
          title={blocked ?? undefined}
        >
          Generate
        </button>
        {generating && (
          <button type="button" onClick={onCancel}>
            Cancel
          </button>
        )}
        <fieldset className="backend">
          <legend>Run on</legend>
          {(['browser', 'server'] as const).map((b) => (
            <label key={b} className="check">
              <input
                type="radio"
                name="backend"
                value={b}
                checked={backend === b}
                onChange={() => onBackend(b)}
                disabled={generating}
              />{' '}
              {b === 'browser' ? 'Browser' : 'Server'}
            </label>
          ))}
        </fieldset>
      </div>
      {model.state === 'loading' && (
        <p className="status" data-testid="model-status">
          {model.progress === null
            ? 'Loading the model…'
            : `Loading the model: ${model.progress.file} ${model.progress.loadedMB.toFixed(1)} / ${model.progress.totalMB.toFixed(1)} MB${model.progress.fromCache ? ' (cached)' : ''}`}
        </p>
      )}
      {model.state === 'failed' && (
        <div className="error" role="alert" data-testid="model-error">
          <p>Could not load the model: {model.message}</p>
          <button type="button" onClick={onRetryLoad}>
            Retry
          </button>
        </div>
      )}
      <p className="status" role="status" data-testid="status-line">
        {status ?? (ready ? 'Ready.' : '')}
        {stale && !generating && status !== null && ' · The timeline changed: Generate to update.'}
      </p>
      {problem !== null && (
        <div className="error" role="alert" data-testid="run-error">
          <p>{problem.message}</p>
          {problem.other !== null && (
            <button type="button" onClick={() => onUseOther(problem.other ?? backend)}>
              Use {BACKEND_NAMES[problem.other]} instead
            </button>
          )}
        </div>
      )}
    </section>
  );
}
