import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { readyTimelines } from './ready';
import {
  badgeOf,
  ground,
  type Grounding,
  parseVocabulary,
  rankOrder,
  similarities,
  understand,
  VocabularyError,
} from './vocabulary';

// Written by the Python reference (amd vectors: model_export/amd/vectors.py _vocabulary_doc); never edited.
const VECTORS = new URL('../../../testdata/vocabulary.json', import.meta.url);

interface Case {
  kind: string;
  prompt: string;
  embedding_q: number[];
  order: number[];
  similarities: number[];
  understanding: {
    nearest: { caption: string; similarity: number }[];
    content: string;
    style: string;
    similarity: number;
    badge: string;
  };
  grounded: number[];
}
interface VectorFile {
  tolerance: number;
  embedding_grid: number;
  grounding: Grounding;
  vocabulary: Record<string, unknown> & { bank: Record<string, unknown> };
  cases: Case[];
}

const doc = JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile;
const vocab = parseVocabulary(doc.vocabulary);
const embeddingOf = (c: Case): Float32Array =>
  Float32Array.from(c.embedding_q, (q) => q / doc.embedding_grid);
// Python rounds the similarities it reports to 4 decimals; a float32-vs-float64 difference may move a value
// sitting on a rounding edge by one unit there.
const ROUNDED = 1e-4 + doc.tolerance;

describe('vocabulary: the port of amd.vocabulary.understand', () => {
  it('covers every badge, so a port that always answers one cannot pass', () => {
    expect(new Set(doc.cases.map((c) => c.understanding.badge))).toEqual(
      new Set(['known', 'unsure', 'unknown']),
    );
  });

  for (const c of doc.cases) {
    it(`${c.kind}: "${c.prompt}"`, () => {
      const emb = embeddingOf(c);
      const sims = similarities(vocab, emb);
      const order = rankOrder(sims, c.order.length);
      expect(order).toEqual(c.order);
      for (let k = 0; k < order.length; k++)
        expect(Math.abs(sims[order[k]] - c.similarities[k])).toBeLessThanOrEqual(doc.tolerance);

      const u = understand(vocab, emb);
      const want = c.understanding;
      expect(u.badge).toBe(want.badge);
      expect(u.content).toBe(want.content);
      expect(u.style).toBe(want.style);
      expect(u.nearest.map((n) => n.caption)).toEqual(want.nearest.map((n) => n.caption));
      expect(Math.abs(u.similarity - want.similarity)).toBeLessThanOrEqual(ROUNDED);
      u.nearest.forEach((n, k) =>
        expect(Math.abs(n.similarity - want.nearest[k].similarity)).toBeLessThanOrEqual(ROUNDED),
      );

      const g = ground(vocab, emb, doc.grounding);
      expect(g.length).toBe(c.grounded.length);
      g.forEach((v, k) => expect(Math.abs(v - c.grounded[k])).toBeLessThanOrEqual(doc.tolerance));
    });
  }

  it('grounding moves a prompt toward the bank, and keep 1 leaves it as it is', () => {
    const c = doc.cases.find((x) => x.kind === 'held-out phrasing') ?? doc.cases[0];
    const emb = embeddingOf(c);
    const best = (e: ArrayLike<number>): number => Math.max(...similarities(vocab, e));
    const g = ground(vocab, emb, doc.grounding);
    expect(Math.hypot(...g)).toBeCloseTo(1, 6);
    expect(best(g)).toBeGreaterThan(best(emb));
    const norm = Math.hypot(...emb);
    ground(vocab, emb, { ...doc.grounding, keep: 1 }).forEach((v, k) =>
      expect(v).toBeCloseTo(emb[k] / norm, 6),
    );
  });

  it('reads the card: every content with takes, minutes and examples', () => {
    const card = doc.vocabulary['card'] as { contents: Record<string, { takes: number }> };
    expect(Object.keys(vocab.card.contents)).toEqual(Object.keys(card.contents));
    for (const [name, entry] of Object.entries(vocab.card.contents)) {
      expect(entry.takes).toBe(card.contents[name].takes);
      expect(entry.examples.length).toBeGreaterThan(0);
    }
  });

  it('badges on the thresholds: known at t_known, unknown below t_unknown, unsure between', () => {
    const t = { unknown: 0.4, known: 0.7 };
    expect(badgeOf(0.7, t)).toBe('known');
    expect(badgeOf(0.6999, t)).toBe('unsure');
    expect(badgeOf(0.4, t)).toBe('unsure');
    expect(badgeOf(0.3999, t)).toBe('unknown');
  });

  it('refuses a damaged file rather than answering from it', () => {
    const bank = doc.vocabulary.bank;
    const cut = { ...doc.vocabulary, bank: { ...bank, captions: (bank['captions'] as string[]).slice(1) } };
    expect(() => parseVocabulary(cut)).toThrow(VocabularyError);
    const crossed = { ...doc.vocabulary, thresholds: { unknown: 0.9, known: 0.5 } };
    expect(() => parseVocabulary(crossed)).toThrow(/above/);
    expect(() => parseVocabulary({ ...doc.vocabulary, bank: { ...bank, int8_base64: '%%%' } })).toThrow(
      VocabularyError,
    );
    expect(() => similarities(vocab, new Float32Array(3))).toThrow(RangeError);
  });
});

describe('ready timelines: what the model does well, from its own captions', () => {
  const ready = readyTimelines(vocab);

  it('offers a few, each of bank captions (so each block is known) with the content and style it names', () => {
    expect(ready.length).toBeGreaterThanOrEqual(2);
    for (const r of ready) {
      expect(r.prompts.length).toBeGreaterThanOrEqual(2);
      for (const p of r.prompts) {
        const i = vocab.captions.indexOf(p);
        expect(i).toBeGreaterThanOrEqual(0);
      }
    }
  });

  it('the style comparison walks in three different styles', () => {
    const styles = ready.find((r) => r.title.includes('three styles'));
    if (styles === undefined) throw new Error('no style comparison offered');
    const picked = styles.prompts.map((p) => vocab.captions.indexOf(p));
    expect(new Set(picked.map((i) => vocab.contentNames[vocab.content[i]]))).toEqual(new Set(['walk']));
    expect(new Set(picked.map((i) => vocab.style[i])).size).toBe(3);
  });
});
