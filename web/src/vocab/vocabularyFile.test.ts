import { describe, expect, it } from 'vitest';
import { fetchModelFiles, MODEL_FILE_NAMES, parseModelsIndex } from '../gen/modelFiles';
import { fileServer as server, sriOf } from '../gen/fileServer.fixture';
import { MemoryCache } from '../gen/memoryCache.fixture';
import { GenerationError } from '../gen/types';

// vocabulary.json rides with the model files: listed in GET /api/models with its sha384, it is fetched,
// checked and cached like them; an older export without it still loads.
const BASE = 'http://127.0.0.1:8000/';
const VOCAB = 'vocabulary.json';
const VOCAB_URL = `${BASE}models/v1/${VOCAB}`;

function content(withVocabulary: boolean): Record<string, Uint8Array> {
  const names: string[] = [...MODEL_FILE_NAMES, ...(withVocabulary ? [VOCAB] : [])];
  return Object.fromEntries(names.map((n, i) => [n, new Uint8Array(200 + i).fill(i + 1)]));
}

function indexOf(files: Record<string, Uint8Array>) {
  const entries = Object.fromEntries(
    Object.entries(files).map(([n, b]) => [n, { url: `/models/v1/${n}`, bytes: b.length, sha384: sriOf(b) }]),
  );
  return parseModelsIndex({ version: 'v1', manifest: {}, files: entries });
}

describe('vocabulary.json with the model files', () => {
  it('is fetched, checked and cached when listed, and read from the cache on the next load', async () => {
    const files = content(true);
    const index = indexOf(files);
    const cache = new MemoryCache();
    const first = server(files);
    const got = await fetchModelFiles(index, { base: BASE, cache, fetchFn: first.fetchFn });
    expect(got[VOCAB]).toEqual(files[VOCAB]);
    expect(first.requests).toContain(VOCAB_URL);
    // Kept, not pruned as another version's entry: the next load reads it from the cache.
    const again = server(files);
    const cached = await fetchModelFiles(index, { base: BASE, cache, fetchFn: again.fetchFn });
    expect(cached[VOCAB]).toEqual(files[VOCAB]);
    expect(again.requests).toEqual([]);
  });

  it('refuses bytes that do not match its hash', async () => {
    const files = content(true);
    const index = indexOf(files);
    const flipped = { ...files, [VOCAB]: files[VOCAB].map((b, i) => (i === 3 ? b ^ 1 : b)) };
    const err = await fetchModelFiles(index, {
      base: BASE,
      cache: null,
      fetchFn: server(flipped).fetchFn,
    }).catch((e: unknown) => e);
    expect(err).toBeInstanceOf(GenerationError);
    expect((err as GenerationError).code).toBe('model_integrity');
    expect((err as GenerationError).file).toBe(VOCAB);
  });

  it('an export without it loads as before, without asking for it', async () => {
    const files = content(false);
    const { fetchFn, requests } = server(files);
    const got = await fetchModelFiles(indexOf(files), { base: BASE, cache: null, fetchFn });
    expect(got[VOCAB]).toBeUndefined();
    expect(requests).not.toContain(VOCAB_URL);
  });

  it('a listed entry of the wrong form is refused like any other file', () => {
    const files = content(true);
    const entries = Object.fromEntries(
      Object.entries(files).map(([n, b]) => [
        n,
        { url: `/models/v1/${n}`, bytes: b.length, sha384: sriOf(b) },
      ]),
    );
    expect(() =>
      parseModelsIndex({ version: 'v1', manifest: {}, files: { ...entries, [VOCAB]: { url: 'x' } } }),
    ).toThrow(/vocabulary\.json/);
  });
});
