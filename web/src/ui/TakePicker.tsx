import type { Take } from '../io/takes';

interface Props {
  takes: readonly Take[];
  /** A take id, or "generated" / "imported". */
  value: string;
  generated: boolean;
  imported: boolean;
  onChange: (value: string) => void;
}

/** The take's name without its source folder ("bandai/…"), which the panel shows beside it. */
function shortName(id: string): string {
  return id.slice(id.lastIndexOf('/') + 1);
}

/** What the view shows: the generated timeline, the imported take, or one of the corpus takes. */
export function TakePicker({ takes, value, generated, imported, onChange }: Props) {
  return (
    <div className="field">
      <label htmlFor="take">Take</label>
      <select id="take" value={value} onChange={(e) => onChange(e.currentTarget.value)}>
        {generated && <option value="generated">Generated timeline</option>}
        {imported && <option value="imported">Imported BVH</option>}
        <optgroup label="Corpus takes">
          {takes.map((take) => (
            <option key={take.id} value={take.id}>
              {shortName(take.id)}
            </option>
          ))}
        </optgroup>
      </select>
    </div>
  );
}
