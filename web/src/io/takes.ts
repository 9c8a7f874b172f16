// The page's data: `data/skeleton.json` and `data/takes.json`, written into web/public/data/ by the
// Python pipeline. Fetched once; features are checked and packed into one typed array per take.
import { parseSkeleton, type Skeleton } from '../core/skeleton';

export interface Take {
  readonly id: string;
  readonly caption: string;
  readonly source: string;
  readonly fps: number;
  readonly nFrames: number;
  /** nFrames × 263, row-major. */
  readonly features: Float64Array;
}

export interface StudioData {
  readonly skeleton: Skeleton;
  readonly takes: readonly Take[];
}

export class DataError extends Error {
  override name = 'DataError';
}

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

/** Validates a parsed takes file against the skeleton's feature width. */
export function parseTakes(data: unknown, skeleton: Skeleton): Take[] {
  if (!isRecord(data) || !Array.isArray(data['takes'])) {
    throw new DataError('takes file: expected {"takes": [...]}');
  }
  const nF = skeleton.nFeatures;
  return data['takes'].map((raw: unknown, i): Take => {
    const where = `takes file: take ${i}`;
    if (!isRecord(raw)) throw new DataError(`${where} is not an object`);
    const { id, caption, source, fps, n_frames: nFrames, features } = raw;
    if (typeof id !== 'string' || id === '') throw new DataError(`${where}: "id" must be a string`);
    if (typeof caption !== 'string') throw new DataError(`${where} (${id}): "caption" must be a string`);
    if (typeof source !== 'string') throw new DataError(`${where} (${id}): "source" must be a string`);
    if (typeof fps !== 'number' || !(fps > 0)) {
      throw new DataError(`${where} (${id}): "fps" must be a positive number`);
    }
    if (typeof nFrames !== 'number' || !Number.isInteger(nFrames) || nFrames < 1) {
      throw new DataError(`${where} (${id}): "n_frames" must be a positive integer`);
    }
    if (!Array.isArray(features) || features.length !== nFrames) {
      throw new DataError(`${where} (${id}): "features" must have n_frames = ${nFrames} rows`);
    }
    const packed = new Float64Array(nFrames * nF);
    features.forEach((row: unknown, t) => {
      if (!Array.isArray(row) || row.length !== nF) {
        throw new DataError(`${where} (${id}): features row ${t} must have ${nF} numbers`);
      }
      for (let k = 0; k < nF; k++) {
        const v: unknown = row[k];
        if (typeof v !== 'number' || !Number.isFinite(v)) {
          throw new DataError(`${where} (${id}): features[${t}][${k}] is not a finite number`);
        }
        packed[t * nF + k] = v;
      }
    });
    return { id, caption, source, fps, nFrames, features: packed };
  });
}

async function fetchJson(url: string): Promise<unknown> {
  const response = await fetch(url);
  if (!response.ok) {
    throw new DataError(
      `${url}: HTTP ${response.status}. The Python pipeline writes it to web/public/data/ ` +
        '(rebuild the web app after it has run)',
    );
  }
  return response.json();
}

/** Loads the skeleton and the takes from `base` (the app's base URL). */
export async function loadStudioData(base: string): Promise<StudioData> {
  const [skeletonJson, takesJson] = await Promise.all([
    fetchJson(`${base}data/skeleton.json`),
    fetchJson(`${base}data/takes.json`),
  ]);
  const skeleton = parseSkeleton(skeletonJson);
  const takes = parseTakes(takesJson, skeleton);
  if (takes.length === 0) throw new DataError('takes file: no takes');
  return { skeleton, takes };
}
