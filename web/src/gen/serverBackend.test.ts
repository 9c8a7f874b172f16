import { afterEach, describe, expect, it, vi } from 'vitest';
import { generateOnServer, parseServerClip } from './serverBackend';
import { GenerationError, type SegmentEvent, type TimelineSpec } from './types';

const spec: TimelineSpec = {
  version: 1,
  model: 'v1',
  blocks: [
    { prompt: 'walk', duration_s: 2.0, seed: 1 },
    { prompt: 'run', duration_s: 2.0, seed: 2 },
  ],
  modes: ['AMD'],
};

function serverClip(frames: number) {
  return {
    fps: 20,
    joints: Array.from({ length: frames }, (_, t) => Array.from({ length: 22 }, (_, j) => [t, j, 0.5])),
    features: Array.from({ length: frames }, () => new Array<number>(263).fill(0.25)),
    segments: [
      { prompt: 'walk', start: 0, end: frames / 2 },
      { prompt: 'run', start: frames / 2, end: frames },
    ],
    spec,
    timings: { total_s: 0.5, per_segment_s: [0.2, 0.3] },
  };
}

afterEach(() => vi.unstubAllGlobals());

describe('parseServerClip', () => {
  it('flattens joints and features into the browser clip layout', () => {
    const clip = parseServerClip(serverClip(80), spec, 1.25);
    expect(clip.frames).toBe(80);
    expect(clip.joints).toHaveLength(80 * 66);
    expect(Array.from(clip.joints.subarray(66 * 3 + 3 * 4, 66 * 3 + 3 * 5))).toEqual([3, 4, 0.5]);
    expect(clip.features).toHaveLength(80 * 263);
    expect(clip.timing).toEqual({
      motionS: 4,
      wallS: 1.25,
      backend: 'server',
      threads: 1,
      perSegmentS: [0.2, 0.3],
    });
  });

  it('refuses joints of another shape', () => {
    const bad = serverClip(4);
    bad.joints[2] = bad.joints[2].slice(0, 21);
    expect(() => parseServerClip(bad, spec, 0)).toThrow(/malformed joints/);
  });
});

describe('generateOnServer', () => {
  it('posts the spec and reports the whole clip as one segment', async () => {
    const fetchMock = vi.fn(() => Promise.resolve(Response.json(serverClip(80))));
    vi.stubGlobal('fetch', fetchMock);
    const events: SegmentEvent[] = [];
    const clip = await generateOnServer(
      'http://h/',
      spec,
      { onSegment: (e) => events.push(e) },
      new AbortController().signal,
    );
    const [url, init] = fetchMock.mock.calls[0] as unknown as [string, RequestInit];
    expect(url).toBe('http://h/api/generate');
    expect(JSON.parse(init.body as string)).toEqual(spec);
    expect(events).toHaveLength(1);
    expect(events[0].blocks).toEqual([0, 1]);
    expect(clip.timing.backend).toBe('server');
  });

  it('maps problem+json codes to typed errors; a busy server offers the browser', async () => {
    const problem = (status: number, code: string) =>
      vi.fn(() => Promise.resolve(Response.json({ code, detail: 'because' }, { status })));
    vi.stubGlobal('fetch', problem(409, 'model_mismatch'));
    const signal = new AbortController().signal;
    await expect(generateOnServer('http://h/', spec, {}, signal)).rejects.toMatchObject({
      code: 'model_mismatch',
    });
    vi.stubGlobal('fetch', problem(503, 'queue_full'));
    const busy = await generateOnServer('http://h/', spec, {}, signal).catch((e: unknown) => e);
    expect(busy).toMatchObject({
      code: 'server_failed',
      backend: 'server',
      offerOtherBackend: true,
      retryable: true,
    });
  });

  it('an unreachable server is server_failed, offering the browser', async () => {
    vi.stubGlobal(
      'fetch',
      vi.fn(() => Promise.reject(new TypeError('connection refused'))),
    );
    const e = await generateOnServer('http://h/', spec, {}, new AbortController().signal).catch(
      (x: unknown) => x,
    );
    expect(e).toMatchObject({ code: 'server_failed' });
    expect((e as GenerationError).offerOtherBackend).toBe(true);
    expect(String(e)).toMatch(/cannot be reached/);
  });
});
