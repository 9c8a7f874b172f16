import type { ModelCache } from './modelFiles';

/** Cache Storage in memory, for the tests of the model files' cache. */
export class MemoryCache implements ModelCache {
  readonly entries = new Map<string, Uint8Array>();
  match(r: string) {
    const b = this.entries.get(r);
    return Promise.resolve(b === undefined ? undefined : new Response(b.slice()));
  }
  async put(r: string, resp: Response) {
    this.entries.set(r, new Uint8Array(await resp.arrayBuffer()));
  }
  delete(r: string) {
    return Promise.resolve(this.entries.delete(r));
  }
  keys() {
    return Promise.resolve([...this.entries.keys()].map((url) => ({ url })));
  }
}
