import type { Take } from '../io/takes';

interface Props {
  takes: readonly Take[];
  value: string;
  onChange: (id: string) => void;
}

/** The take's name without its source folder ("bandai/…"), which the panel shows beside it. */
function shortName(id: string): string {
  return id.slice(id.lastIndexOf('/') + 1);
}

export function TakePicker({ takes, value, onChange }: Props) {
  return (
    <div className="field">
      <label htmlFor="take">Take</label>
      <select id="take" value={value} onChange={(e) => onChange(e.currentTarget.value)}>
        {takes.map((take) => (
          <option key={take.id} value={take.id}>
            {shortName(take.id)}
          </option>
        ))}
      </select>
    </div>
  );
}
