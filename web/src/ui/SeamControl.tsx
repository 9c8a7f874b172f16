import { LIMITS } from '../core/limits';
import type { SeamReadout, SeamReference } from '../timeline/seamMetrics';

interface Props {
  seam: number;
  mode: string;
  error: string | undefined;
  readout: SeamReadout | null;
  reference: SeamReference;
  onChange: (mode: string) => void;
}

const MODE_TITLES: Readonly<Record<string, string>> = {
  AMD: 'AMD: the later block is conditioned on the earlier one, blended at its start',
  J: 'J: both prompts joined into one generation',
  I: 'I: independent blocks, interpolated across the seam',
  F: 'F: independent blocks, the seam re-noised and inpainted',
};

// A figure this many times the real data's is flagged: visible before export.
const HIGH_RATIO = 1.5;

function Figure({
  label,
  value,
  reference,
  percent,
}: {
  label: string;
  value: number;
  reference: number | undefined;
  percent: boolean;
}) {
  const show = (v: number): string => (percent ? `${(v * 100).toFixed(0)}%` : v.toFixed(3));
  const high = reference !== undefined && value > HIGH_RATIO * reference;
  return (
    <span className={high ? 'figure high' : 'figure'}>
      {label} {show(value)}
      {reference !== undefined && ` (real ${show(reference)})`}
    </span>
  );
}

/** The transition between blocks `seam` and `seam + 1`: its mode and, once generated, its quality. */
export function SeamControl({ seam, mode, error, readout, reference, onChange }: Props) {
  const id = `seam-${seam}`;
  const label = `Transition ${seam + 1} to ${seam + 2}`;
  return (
    <li className="seam" aria-label={label}>
      <label htmlFor={id}>{label}</label>
      <select
        id={id}
        value={mode}
        title={MODE_TITLES[mode]}
        aria-invalid={error !== undefined}
        onChange={(e) => onChange(e.currentTarget.value)}
      >
        {LIMITS.modes.map((m) => (
          <option key={m} value={m} title={MODE_TITLES[m]}>
            {m}
          </option>
        ))}
      </select>
      {readout !== null && (
        <span className="seam-readout" data-testid={`seam-readout-${seam + 1}`}>
          <Figure
            label="jerk"
            value={readout.peakJerk}
            reference={reference.transition_jerk}
            percent={false}
          />{' '}
          <Figure label="skate" value={readout.footSkate} reference={reference.foot_skate} percent />
        </span>
      )}
      {error !== undefined && (
        <p className="error" role="alert">
          {error}
        </p>
      )}
    </li>
  );
}
