// Short links through the backend: POST /api/clips stores the clip and answers {id, url}; /c/<id>
// serves the studio, which reads GET /api/clips/<id>. Without a backend (static hosting) both fail
// with a message, and the fragment link still works.

import { isClipId } from '../core/validator';
import type { Clip, TimelineSpec } from '../gen/types';
import { clipBody, readStoredClip, type StoredClip } from './clipJson';

export type ShortLink =
  { readonly ok: true; readonly url: string } | { readonly ok: false; readonly message: string };

/** The problem+json "detail" (or title) of a failed response, for the message. */
async function problemText(response: Response): Promise<string> {
  try {
    const body: unknown = await response.json();
    if (typeof body === 'object' && body !== null) {
      const { detail, title } = body as { detail?: unknown; title?: unknown };
      if (typeof detail === 'string') return detail;
      if (typeof title === 'string') return title;
    }
  } catch {
    // not JSON: the status says enough
  }
  return `HTTP ${response.status}`;
}

export async function createShortLink(clip: Clip, spec: TimelineSpec, origin: string): Promise<ShortLink> {
  let response: Response;
  try {
    response = await fetch('/api/clips', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: clipBody(clip, spec),
    });
  } catch {
    return { ok: false, message: 'Short link unavailable: the server cannot be reached.' };
  }
  if (!response.ok) return { ok: false, message: `Short link unavailable: ${await problemText(response)}` };
  const created: unknown = await response.json().catch(() => null);
  const id = (created as { id?: unknown } | null)?.id;
  if (typeof id !== 'string' || !isClipId(id))
    return { ok: false, message: 'Short link unavailable: the server answered oddly.' };
  return { ok: true, url: `${origin}/c/${id}` };
}

/** The id in a /c/<id> path, or null for any other page. */
export function clipIdFromPath(pathname: string): string | null {
  const m = /^\/c\/([^/]+)$/.exec(pathname);
  return m === null ? null : m[1];
}

export async function fetchStoredClip(id: string): Promise<StoredClip> {
  if (!isClipId(id))
    return { ok: false, message: 'This short link is not valid (the clip id is malformed).' };
  let response: Response;
  try {
    response = await fetch(`/api/clips/${id}`);
  } catch {
    return { ok: false, message: 'The stored clip could not be loaded: the server cannot be reached.' };
  }
  if (response.status === 404) return { ok: false, message: 'This short link points to no stored clip.' };
  if (!response.ok)
    return { ok: false, message: `The stored clip could not be loaded: ${await problemText(response)}` };
  const doc: unknown = await response.json().catch(() => null);
  return readStoredClip(doc);
}
