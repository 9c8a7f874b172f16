import { describe, expect, it } from 'vitest';
import {
  MODEL_FILE_NAMES,
  fetchModelFiles,
  parseModelsIndex,
  sri384,
  type FetchProgress,
  type ModelsIndex,
} from './modelFiles';
import { fileServer as server, sriOf } from './fileServer.fixture';
import { MemoryCache } from './memoryCache.fixture';
import { GenerationError } from './types';

const BASE = 'http://127.0.0.1:8000/';

// Distinct contents per file, sizes in the hundreds of kB so the stream arrives in several chunks.
function files(): Record<string, Uint8Array> {
  const out: Record<string, Uint8Array> = {};
  MODEL_FILE_NAMES.forEach((name, i) => {
    const b = new Uint8Array(1000 * (i + 1) + 37);
    for (let k = 0; k < b.length; k++) b[k] = (k * 31 + i * 7) & 0xff;
    out[name] = b;
  });
  return out;
}

function indexFor(content: Record<string, Uint8Array>): ModelsIndex {
  const entries: Record<string, unknown> = {};
  for (const name of MODEL_FILE_NAMES) {
    const url =
      name.startsWith('text') || name === 'tokenizer.json' ? `/models/text/${name}` : `/models/v1/${name}`;
    entries[name] = { url, bytes: content[name].length, sha384: sriOf(content[name]) };
  }
  return parseModelsIndex({ version: 'v1', manifest: { version: 'v1' }, files: entries });
}

async function failure(p: Promise<unknown>): Promise<GenerationError> {
  try {
    await p;
  } catch (e) {
    if (e instanceof GenerationError) return e;
    throw e;
  }
  throw new Error('expected a GenerationError');
}

describe('sri384', () => {
  it('equals the SRI form of node:crypto sha384', async () => {
    const b = new TextEncoder().encode('abc');
    expect(await sri384(b)).toBe(sriOf(b));
    expect(await sri384(b)).toBe('sha384-ywB1P0WjXou1oD1pmsZQBycsMqsO3tFjGotgWkP/W+2AhgcroefMI1i67KE0yCWn');
  });
});

describe('fetchModelFiles', () => {
  it('downloads every file, reports progress in bytes up to the total, and caches them', async () => {
    const content = files();
    const index = indexFor(content);
    const { fetchFn, requests } = server(content);
    const cache = new MemoryCache();
    const progress: FetchProgress[] = [];
    const got = await fetchModelFiles(index, {
      base: BASE,
      cache,
      fetchFn,
      onProgress: (p) => progress.push(p),
    });
    for (const name of MODEL_FILE_NAMES) expect(got[name]).toEqual(content[name]);
    const total = MODEL_FILE_NAMES.reduce((s, n) => s + content[n].length, 0);
    expect(progress.at(-1)).toMatchObject({ loaded: total, total, fromCache: false });
    for (let i = 1; i < progress.length; i++)
      expect(progress[i].loaded).toBeGreaterThanOrEqual(progress[i - 1].loaded);
    expect(requests).toHaveLength(MODEL_FILE_NAMES.length);
    expect(cache.entries.size).toBe(MODEL_FILE_NAMES.length);
  });

  it('reads a second load from the cache without the network', async () => {
    const content = files();
    const index = indexFor(content);
    const cache = new MemoryCache();
    await fetchModelFiles(index, { base: BASE, cache, fetchFn: server(content).fetchFn });
    const again = server(content);
    const progress: FetchProgress[] = [];
    const got = await fetchModelFiles(index, {
      base: BASE,
      cache,
      fetchFn: again.fetchFn,
      onProgress: (p) => progress.push(p),
    });
    expect(again.requests).toHaveLength(0);
    expect(got['denoiser.onnx']).toEqual(content['denoiser.onnx']);
    expect(progress.every((p) => p.fromCache)).toBe(true);
  });

  it('re-checks cached bytes: a damaged entry is dropped and fetched again', async () => {
    const content = files();
    const index = indexFor(content);
    const cache = new MemoryCache();
    await fetchModelFiles(index, { base: BASE, cache, fetchFn: server(content).fetchFn });
    const key = [...cache.entries.keys()].find((k) => k.includes('duration.onnx')) ?? '';
    const damaged = cache.entries.get(key)?.slice() ?? new Uint8Array();
    damaged[10] ^= 0xff;
    cache.entries.set(key, damaged);
    const again = server(content);
    const got = await fetchModelFiles(index, { base: BASE, cache, fetchFn: again.fetchFn });
    expect(again.requests).toEqual([`${BASE}models/v1/duration.onnx`]);
    expect(got['duration.onnx']).toEqual(content['duration.onnx']);
    expect(cache.entries.get(key)).toEqual(content['duration.onnx']);
  });

  it('a 404 is model_unavailable naming the file, retryable', async () => {
    const content = files();
    const { fetchFn } = server(content, { 'stats.json': 404 });
    const e = await failure(fetchModelFiles(indexFor(content), { base: BASE, cache: null, fetchFn }));
    expect(e.code).toBe('model_unavailable');
    expect(e.file).toBe('stats.json');
    expect(e.message).toContain('404');
    expect(e.retryable).toBe(true);
  });

  it('a flipped byte is model_integrity, and nothing is cached for that file', async () => {
    const content = files();
    const index = indexFor(content);
    const served = { ...content, 'denoiser.onnx': content['denoiser.onnx'].slice() };
    served['denoiser.onnx'][500] ^= 0x01;
    const cache = new MemoryCache();
    const e = await failure(fetchModelFiles(index, { base: BASE, cache, fetchFn: server(served).fetchFn }));
    expect(e.code).toBe('model_integrity');
    expect(e.file).toBe('denoiser.onnx');
    expect(e.retryable).toBe(true);
    expect([...cache.entries.keys()].some((k) => k.includes('denoiser.onnx'))).toBe(false);
  });

  it('prunes cache entries of other versions', async () => {
    const content = files();
    const cache = new MemoryCache();
    cache.entries.set(`${BASE}models/old/denoiser.onnx?sri=x`, new Uint8Array(3));
    await fetchModelFiles(indexFor(content), { base: BASE, cache, fetchFn: server(content).fetchFn });
    expect([...cache.entries.keys()].some((k) => k.includes('/old/'))).toBe(false);
  });
});

describe('parseModelsIndex', () => {
  it('refuses an index without a file or with a hash that is not SRI sha384', () => {
    const content = files();
    const ok = indexFor(content);
    const missing: Partial<typeof ok.files> = { ...ok.files };
    delete missing['tokenizer.json'];
    expect(() => parseModelsIndex({ ...ok, files: missing })).toThrow(/tokenizer.json/);
    const badHash = { ...ok.files, 'stats.json': { ...ok.files['stats.json'], sha384: 'sha256-abc' } };
    expect(() => parseModelsIndex({ ...ok, files: badHash })).toThrow(/sha384/);
  });
});
