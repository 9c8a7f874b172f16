import { createHash } from 'node:crypto';

/** The SRI form of node:crypto's sha384, to list files in a models index. */
export function sriOf(bytes: Uint8Array): string {
  return `sha384-${createHash('sha384').update(bytes).digest('base64')}`;
}

/**
 * A server answering from `content` by file name (a name missing from it, or given a status other than 200,
 * gets that status, 404 by default), recording every URL asked for.
 */
export function fileServer(content: Record<string, Uint8Array>, status: Record<string, number> = {}) {
  const requests: string[] = [];
  const fetchFn = ((input: string | URL) => {
    const url = String(input);
    requests.push(url);
    const name = url.split('/').pop() ?? '';
    const code = status[name] ?? (name in content ? 200 : 404);
    if (code !== 200) return Promise.resolve(new Response('not found', { status: code }));
    return Promise.resolve(new Response(content[name] as Uint8Array<ArrayBuffer>, { status: 200 }));
  }) as typeof fetch;
  return { fetchFn, requests };
}
