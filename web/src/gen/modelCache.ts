// The browser's side of model loading: Cache Storage and fetch. Kept apart from modelFiles.ts so the
// logic there is tested in Node with an in-memory cache.
import { CACHE_NAME, type FetchFn, type ModelCache } from './modelFiles';

// no-store: Cache Storage keeps the one checked copy; the HTTP cache would hold a second, and a retry
// after a bad download must reach the server again.
export const fetchNoStore: FetchFn = (url) => fetch(url, { cache: 'no-store' });

/** Cache Storage where the context has it (secure contexts), else none: files are then fetched every load. */
export async function openModelCache(): Promise<ModelCache | null> {
  if (typeof caches === 'undefined') return null;
  try {
    const cache = await caches.open(CACHE_NAME);
    return {
      match: (r) => cache.match(r),
      put: (r, resp) => cache.put(r, resp),
      delete: (r) => cache.delete(r),
      keys: () => cache.keys(),
    };
  } catch {
    return null; // e.g. storage disabled: still works, without the cache
  }
}
