import { useId, useState } from 'react';
import type { VocabularyInfo } from '../vocab/feedback';

interface Props {
  /** undefined: not loaded yet; null: this model has no vocabulary card. */
  info: VocabularyInfo | null | undefined;
}

const TITLE = 'What this model knows';

function minutes(m: number): string {
  return m >= 10 ? m.toFixed(0) : m.toFixed(1);
}

/** The vocabulary card (issue 8): every content with takes, minutes and examples; styles; dance styles. */
export function VocabularyPanel({ info }: Props) {
  const [open, setOpen] = useState(false);
  const panelId = useId();
  const headingId = useId();
  return (
    <div className="vocabulary">
      <button type="button" aria-expanded={open} aria-controls={panelId} onClick={() => setOpen(!open)}>
        {TITLE}
      </button>
      {open && (
        <section id={panelId} className="vocabulary-card" aria-labelledby={headingId}>
          <h2 id={headingId}>{TITLE}</h2>
          {info === undefined && <p className="note">Loading the model…</p>}
          {info === null && <p className="note">This model came without a vocabulary card.</p>}
          {info !== undefined && info !== null && (
            <>
              <p className="note">
                Trained on these motions only. A prompt close to their captions is marked known (similarity ≥{' '}
                {info.thresholds.known.toFixed(2)}), one far from all of them unknown (below{' '}
                {info.thresholds.unknown.toFixed(2)}).
              </p>
              <table className="vocabulary-contents" aria-label="Contents">
                <thead>
                  <tr>
                    <th scope="col">Content</th>
                    <th scope="col">Takes</th>
                    <th scope="col">Minutes</th>
                    <th scope="col">Example captions</th>
                  </tr>
                </thead>
                <tbody>
                  {Object.entries(info.card.contents).map(([name, c]) => (
                    <tr key={name} data-content={name}>
                      <th scope="row">{name}</th>
                      <td>{c.takes}</td>
                      <td>{minutes(c.minutes)}</td>
                      <td>{c.examples.join(' · ')}</td>
                    </tr>
                  ))}
                </tbody>
              </table>
              <h3>Styles</h3>
              <ul className="vocabulary-styles" aria-label="Styles">
                {Object.entries(info.card.styles).map(([name, s]) => (
                  <li key={name}>
                    {name}{' '}
                    <span className="note">
                      ({s.takes} takes, {minutes(s.minutes)} min)
                    </span>
                  </li>
                ))}
              </ul>
              <h3>Dance styles</h3>
              {info.card.danceStyles.length > 0 ? (
                <ul className="vocabulary-styles" aria-label="Dance styles">
                  {info.card.danceStyles.map((name) => (
                    <li key={name}>{name}</li>
                  ))}
                </ul>
              ) : (
                <p className="note">None: this model was not trained on dance.</p>
              )}
            </>
          )}
        </section>
      )}
    </div>
  );
}
