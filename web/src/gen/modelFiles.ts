// The model files, from GET /api/models (interfaces: {version, manifest, files: {NAME: {url, bytes,
// sha384}}}). Every file is checked against its sha384 (the SRI form the manifest gives) whether it came
// from the network or from Cache Storage, so a stale or damaged cache entry is dropped and fetched again,
// and bytes that still do not match are refused with a typed error the UI offers "Retry" for.
//
// Why not fetch(url, {integrity}): the browser then resolves only after the whole body, so there is no
// download progress, and a 404 and a hash mismatch become the same TypeError. Hashing the streamed bytes
// with SubtleCrypto checks the same SHA-384 and tells the two apart.
import { GenerationError } from './types';

export const MODEL_FILE_NAMES = [
  'denoiser.onnx',
  'duration.onnx',
  'stats.json',
  'skeleton.json',
  'text_encoder.onnx',
  'tokenizer.json',
] as const;
export type ModelFileName = (typeof MODEL_FILE_NAMES)[number];
/** Files an export may lack (older exports): fetched and checked like the rest when the index lists them. */
export const OPTIONAL_MODEL_FILE_NAMES = ['vocabulary.json'] as const;
export type OptionalModelFileName = (typeof OPTIONAL_MODEL_FILE_NAMES)[number];
type AnyModelFileName = ModelFileName | OptionalModelFileName;

export interface ModelFileEntry {
  url: string;
  bytes: number;
  sha384: string;
}

export interface ModelsIndex {
  version: string;
  manifest: Record<string, unknown>;
  files: Record<ModelFileName, ModelFileEntry> & Partial<Record<OptionalModelFileName, ModelFileEntry>>;
}

/** The bytes of every file of an index: the required ones, and the optional ones it lists. */
export type ModelFileBytes = Record<ModelFileName, Uint8Array> &
  Partial<Record<OptionalModelFileName, Uint8Array>>;

function fileNames(index: ModelsIndex): AnyModelFileName[] {
  return [...MODEL_FILE_NAMES, ...OPTIONAL_MODEL_FILE_NAMES.filter((n) => index.files[n] !== undefined)];
}

/** Bytes so far over the whole set; MB = 10^6 bytes. */
export interface FetchProgress {
  file: AnyModelFileName;
  loaded: number;
  total: number;
  fromCache: boolean;
}

/** The part of the Cache Storage API used here, so that tests can pass an in-memory one. */
export interface ModelCache {
  match(request: string): Promise<Response | undefined>;
  put(request: string, response: Response): Promise<void>;
  delete(request: string): Promise<boolean>;
  keys(): Promise<readonly { url: string }[]>;
}

export const CACHE_NAME = 'amd-models-v1';

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

const SRI = /^sha384-[A-Za-z0-9+/]{64}$/;

/** Checks the shape of GET /api/models; a broken answer is the server's fault, reported as unavailable. */
export function parseModelsIndex(data: unknown): ModelsIndex {
  const bad = (what: string): never => {
    throw new GenerationError('model_unavailable', `GET /api/models: ${what}`, 'browser');
  };
  if (!isRecord(data)) return bad('expected an object');
  const { version, manifest, files } = data;
  if (typeof version !== 'string' || version === '') return bad('"version" must be a non-empty string');
  if (!isRecord(manifest)) return bad('"manifest" must be an object');
  if (!isRecord(files)) return bad('"files" must be an object');
  const out: Partial<Record<AnyModelFileName, ModelFileEntry>> = {};
  for (const name of [...MODEL_FILE_NAMES, ...OPTIONAL_MODEL_FILE_NAMES]) {
    const f = files[name];
    if (f === undefined && (OPTIONAL_MODEL_FILE_NAMES as readonly string[]).includes(name)) continue;
    if (!isRecord(f)) return bad(`files["${name}"] is missing`);
    const { url, bytes, sha384 } = f;
    if (typeof url !== 'string' || typeof bytes !== 'number' || !Number.isInteger(bytes) || bytes < 0) {
      return bad(`files["${name}"] needs a url and a byte count`);
    }
    if (typeof sha384 !== 'string' || !SRI.test(sha384))
      return bad(`files["${name}"].sha384 is not sha384-<base64>`);
    out[name] = { url, bytes, sha384 };
  }
  return { version, manifest, files: out as ModelsIndex['files'] };
}

/** "sha384-<base64>" of some bytes. */
export async function sri384(bytes: Uint8Array): Promise<string> {
  const digest = new Uint8Array(await crypto.subtle.digest('SHA-384', bytes as Uint8Array<ArrayBuffer>));
  let binary = '';
  for (const b of digest) binary += String.fromCharCode(b);
  return `sha384-${btoa(binary)}`;
}

// One cache entry per (url, hash): a new version of an unversioned URL (/models/text/...) never reads the old.
function cacheKey(url: string, entry: ModelFileEntry): string {
  const u = new URL(url);
  u.searchParams.set('sri', entry.sha384);
  return u.href;
}

async function readWithProgress(response: Response, onChunk: (n: number) => void): Promise<Uint8Array> {
  const reader = response.body?.getReader();
  if (reader === undefined) {
    const all = new Uint8Array(await response.arrayBuffer());
    onChunk(all.length);
    return all;
  }
  const chunks: Uint8Array[] = [];
  let size = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    chunks.push(value);
    size += value.length;
    onChunk(value.length);
  }
  const out = new Uint8Array(size);
  let at = 0;
  for (const c of chunks) {
    out.set(c, at);
    at += c.length;
  }
  return out;
}

export interface FetchModelOptions {
  /** Absolute base for the index's relative URLs (the page's origin). */
  base: string;
  cache: ModelCache | null;
  onProgress?: (p: FetchProgress) => void;
  /** GET of one absolute URL (browser: fetch without the HTTP cache, see modelCache.ts). */
  fetchFn: FetchFn;
}

export type FetchFn = (url: string) => Promise<Response>;

/** GET /api/models, checked. */
export async function fetchModelsIndex(base: string, fetchFn: FetchFn): Promise<ModelsIndex> {
  let response: Response;
  try {
    response = await fetchFn(new URL('api/models', base).href);
  } catch (e) {
    throw new GenerationError('model_unavailable', `GET /api/models failed: ${String(e)}`, 'browser');
  }
  if (!response.ok) {
    throw new GenerationError('model_unavailable', `GET /api/models answered ${response.status}`, 'browser');
  }
  return parseModelsIndex(await response.json());
}

/**
 * The bytes of every model file, each checked against its sha384: from the cache when its entry matches
 * (a mismatching entry is deleted), else from the network (and then cached). Entries of other versions are
 * pruned afterwards.
 */
export async function fetchModelFiles(
  index: ModelsIndex,
  options: FetchModelOptions,
): Promise<ModelFileBytes> {
  const { base, cache, onProgress, fetchFn } = options;
  const names = fileNames(index);
  const entryOf = (name: AnyModelFileName): ModelFileEntry => index.files[name] as ModelFileEntry;
  const total = names.reduce((sum, name) => sum + entryOf(name).bytes, 0);
  let loaded = 0;
  const out: Partial<Record<AnyModelFileName, Uint8Array>> = {};
  const keep = new Set<string>();

  for (const name of names) {
    const entry = entryOf(name);
    const url = new URL(entry.url, base).href;
    const key = cacheKey(url, entry);
    keep.add(key);
    const before = loaded;

    const cached = cache === null ? undefined : await cache.match(key);
    if (cached !== undefined) {
      const bytes = new Uint8Array(await cached.arrayBuffer());
      if ((await sri384(bytes)) === entry.sha384) {
        loaded += bytes.length;
        onProgress?.({ file: name, loaded, total, fromCache: true });
        out[name] = bytes;
        continue;
      }
      await cache?.delete(key); // damaged or stale: fetch it again
    }

    let response: Response;
    try {
      response = await fetchFn(url);
    } catch (e) {
      throw new GenerationError(
        'model_unavailable',
        `${name}: download failed (${String(e)})`,
        'browser',
        name,
      );
    }
    if (!response.ok) {
      throw new GenerationError(
        'model_unavailable',
        `${name}: the server answered ${response.status} for ${entry.url}`,
        'browser',
        name,
      );
    }
    const bytes = await readWithProgress(response, (n) => {
      loaded += n;
      onProgress?.({ file: name, loaded, total, fromCache: false });
    });
    const got = await sri384(bytes);
    if (got !== entry.sha384) {
      throw new GenerationError(
        'model_integrity',
        `${name}: the downloaded bytes do not match the manifest's hash (${bytes.length} bytes, ${got}); refused`,
        'browser',
        name,
      );
    }
    loaded = before + bytes.length;
    out[name] = bytes;
    if (cache !== null) {
      const stored = new Response(bytes as Uint8Array<ArrayBuffer>, {
        headers: { 'Content-Type': 'application/octet-stream' },
      });
      await cache.put(key, stored);
    }
  }

  if (cache !== null) {
    for (const request of await cache.keys()) {
      if (!keep.has(request.url)) await cache.delete(request.url);
    }
  }
  return out as ModelFileBytes;
}
