import { useRef } from 'react';

export interface ShareState {
  readonly link: string | null;
  readonly shortLink: string | null;
  /** Why there is no (short) link, shown beside the Share button. */
  readonly message: string | null;
  readonly busy: boolean;
}

export interface ImportState {
  /** What the first block continues from, for the readout. */
  readonly summary: string | null;
  readonly error: string | null;
}

interface Props {
  canShare: boolean;
  hasClip: boolean;
  share: ShareState;
  imported: ImportState;
  /** Null when the exporter is not in this build: the button is off and says why. */
  exportBvh: (() => void) | null;
  exportGlb: (() => void) | null;
  onShare: () => void;
  onExportJson: () => void;
  onImport: (file: File) => void;
  onClearImport: () => void;
}

const NO_EXPORTER = 'The exporter (web/src/io) is not part of this build yet';

/** Share, the three exports and the BVH import, each with its message beside it. */
export function ShareExportBar(props: Props) {
  const { share, imported, hasClip } = props;
  const file = useRef<HTMLInputElement>(null);
  const needClip = hasClip ? undefined : 'Generate a clip first';
  return (
    <section className="share" aria-label="Share and export">
      <div className="row wrap">
        <button type="button" onClick={props.onShare} disabled={!props.canShare || share.busy}>
          Share
        </button>
        <button
          type="button"
          onClick={props.exportBvh ?? undefined}
          disabled={props.exportBvh === null || !hasClip}
          title={props.exportBvh === null ? NO_EXPORTER : needClip}
        >
          Export BVH
        </button>
        <button
          type="button"
          onClick={props.exportGlb ?? undefined}
          disabled={props.exportGlb === null || !hasClip}
          title={props.exportGlb === null ? NO_EXPORTER : needClip}
        >
          Export GLB
        </button>
        <button type="button" onClick={props.onExportJson} disabled={!hasClip} title={needClip}>
          Export JSON
        </button>
        <button type="button" onClick={() => file.current?.click()}>
          Import BVH
        </button>
        <input
          ref={file}
          type="file"
          accept=".bvh"
          hidden
          data-testid="import-bvh-file"
          onChange={(e) => {
            const f = e.currentTarget.files?.[0];
            e.currentTarget.value = ''; // the same file again is a new import
            if (f !== undefined) props.onImport(f);
          }}
        />
      </div>
      {share.link !== null && (
        <div className="field">
          <label htmlFor="share-link">Share link</label>
          <input
            id="share-link"
            type="text"
            readOnly
            value={share.link}
            onFocus={(e) => e.currentTarget.select()}
          />
        </div>
      )}
      {share.shortLink !== null && (
        <div className="field">
          <label htmlFor="short-link">Short link</label>
          <input
            id="short-link"
            type="text"
            readOnly
            value={share.shortLink}
            onFocus={(e) => e.currentTarget.select()}
          />
        </div>
      )}
      {share.message !== null && (
        <p className="note" role="status" data-testid="share-message">
          {share.message}
        </p>
      )}
      {imported.summary !== null && (
        <p className="note" data-testid="import-summary">
          {imported.summary}{' '}
          <button type="button" className="link" onClick={props.onClearImport}>
            Remove
          </button>
        </p>
      )}
      {imported.error !== null && (
        <p className="error" role="alert" data-testid="import-error">
          {imported.error}
        </p>
      )}
    </section>
  );
}
