import { describe, expect, it } from 'vitest';
import type { MusicAnalysis } from '../api/types';
import { LIMITS } from '../core/limits';
import { analyzeTrack, problemMessage, sniffAudio } from './analyzeTrack';

const ascii = (text: string): number[] => Array.from(new TextEncoder().encode(text));
const WAV_HEAD = new Uint8Array([...ascii('RIFF'), 0, 0, 0, 0, ...ascii('WAVE')]);

function file(bytes: Uint8Array, name = 'track.wav', type = 'audio/wav'): Blob & { name: string } {
  return Object.assign(new Blob([bytes as Uint8Array<ArrayBuffer>], { type }), { name });
}

const ANSWER: MusicAnalysis = {
  format: 'wav',
  codec: 'pcm_16',
  channels: 1,
  sample_rate_hz: 22050,
  duration_s: 2,
  tempo_bpm: 120,
  beats_s: [0, 0.5, 1, 1.5],
  downbeats_s: [0],
  onset: { fps: LIMITS.music.onset_fps, values: [1, 0, 0.5, 0] },
};

function answering(status: number, body: unknown): { fetchFn: typeof fetch; calls: RequestInit[] } {
  const calls: RequestInit[] = [];
  const fetchFn = ((_url: string, init: RequestInit) => {
    calls.push(init);
    return Promise.resolve(
      new Response(JSON.stringify(body), { status, headers: { 'Content-Type': 'application/json' } }),
    );
  }) as typeof fetch;
  return { fetchFn, calls };
}

describe('Upload music', () => {
  it('recognises the containers the backend accepts by their first bytes', () => {
    expect(sniffAudio(WAV_HEAD)).toBe('wav');
    expect(sniffAudio(new TextEncoder().encode('fLaC....'))).toBe('flac');
    expect(sniffAudio(new TextEncoder().encode('OggS....'))).toBe('ogg');
    expect(sniffAudio(new TextEncoder().encode('ID3.....'))).toBe('mp3');
    expect(sniffAudio(new Uint8Array([0xff, 0xfb, 0x90, 0]))).toBe('mp3');
    expect(sniffAudio(new Uint8Array([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]))).toBeNull();
  });

  it('sends the raw bytes and keeps the backend analysis', async () => {
    const { fetchFn, calls } = answering(200, ANSWER);
    const bytes = new Uint8Array(64);
    bytes.set(WAV_HEAD);
    const result = await analyzeTrack(file(bytes, 'song.wav'), LIMITS, fetchFn);
    expect(result).toEqual({
      ok: true,
      analysis: {
        title: 'song.wav',
        durationS: 2,
        tempoBpm: 120,
        beatsS: ANSWER.beats_s,
        downbeatsS: ANSWER.downbeats_s,
        onset: ANSWER.onset.values,
        by: 'server',
      },
    });
    expect(calls).toHaveLength(1);
    expect((calls[0].body as ArrayBuffer).byteLength).toBe(64);
    expect(calls[0].headers).toEqual({ 'Content-Type': 'audio/wav' });
  });

  it('says the backend problem codes in words and refuses silence', async () => {
    const bytes = new Uint8Array(64);
    bytes.set(WAV_HEAD);
    for (const code of ['audio_too_long', 'decode_failed', 'unsupported_media', 'rate_limited']) {
      const { fetchFn } = answering(code === 'rate_limited' ? 429 : 422, { code });
      const result = await analyzeTrack(file(bytes), LIMITS, fetchFn);
      expect(result).toEqual({ ok: false, code, message: problemMessage(code) });
    }
    expect(problemMessage('audio_too_long')).toContain(`${LIMITS.audio_decoded_s / 60} minutes`);
    const silent = answering(200, {
      ...ANSWER,
      tempo_bpm: null,
      beats_s: [],
      downbeats_s: [],
      onset: { fps: 20, values: [0, 0] },
    });
    expect(await analyzeTrack(file(bytes), LIMITS, silent.fetchFn)).toMatchObject({
      ok: false,
      code: 'silent',
    });
  });

  it('refuses an empty file, a file over the upload limit and a non-audio file before sending anything', async () => {
    const { fetchFn, calls } = answering(200, ANSWER);
    expect(await analyzeTrack(file(new Uint8Array(0)), LIMITS, fetchFn)).toMatchObject({ code: 'empty' });
    const big = new Uint8Array(LIMITS.audio_upload_bytes + 1);
    big.set(WAV_HEAD);
    expect(await analyzeTrack(file(big), LIMITS, fetchFn)).toMatchObject({ code: 'body_too_large' });
    const png = new Uint8Array([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0, 0, 0, 13]);
    expect(await analyzeTrack(file(png, 'a.png', 'image/png'), LIMITS, fetchFn)).toMatchObject({
      code: 'unsupported_media',
    });
    expect(calls).toHaveLength(0);
  });
});
