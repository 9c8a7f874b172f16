import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { PromptFeedback } from './feedback';
import { parseVocabulary } from './vocabulary';

// The vocabulary of the Python vectors (testdata/vocabulary.json) and their prompts' embeddings, as an
// encoder that knows exactly those prompts.
const doc = JSON.parse(
  readFileSync(new URL('../../../testdata/vocabulary.json', import.meta.url), 'utf8'),
) as {
  embedding_grid: number;
  vocabulary: unknown;
  cases: { prompt: string; embedding_q: number[]; understanding: { badge: string; content: string } }[];
};
const vocab = parseVocabulary(doc.vocabulary);

function encoder(): { embed: (t: string) => Promise<Float32Array>; calls: string[] } {
  const calls: string[] = [];
  const embed = (t: string): Promise<Float32Array> => {
    calls.push(t);
    const c = doc.cases.find((x) => x.prompt === t);
    if (c === undefined) return Promise.reject(new Error('encoder failed'));
    return Promise.resolve(Float32Array.from(c.embedding_q, (q) => q / doc.embedding_grid));
  };
  return { embed, calls };
}

describe('prompt feedback in the worker', () => {
  it('answers what understand answers, and embeds a prompt once', async () => {
    const { embed, calls } = encoder();
    const f = new PromptFeedback(vocab, embed);
    for (const c of doc.cases) {
      const u = await f.understand(c.prompt);
      expect(u.badge).toBe(c.understanding.badge);
      expect(u.content).toBe(c.understanding.content);
    }
    await f.understand(doc.cases[0].prompt);
    expect(calls.filter((t) => t === doc.cases[0].prompt)).toHaveLength(1);
  });

  it('refuses what the validator refuses, and never reaches the encoder with it', async () => {
    const { embed, calls } = encoder();
    const f = new PromptFeedback(vocab, embed);
    for (const bad of ['', '   ', 'a\tperson walks', 'x'.repeat(10_000)])
      await expect(f.understand(bad)).rejects.toThrow(/not valid/);
    expect(calls).toEqual([]);
  });

  it('a failing encoder gives no answer (and keeps none)', async () => {
    const { embed, calls } = encoder();
    const f = new PromptFeedback(vocab, embed);
    await expect(f.understand('a prompt the encoder fails on')).rejects.toThrow('encoder failed');
    await expect(f.understand('a prompt the encoder fails on')).rejects.toThrow('encoder failed');
    expect(calls).toHaveLength(2);
  });

  it('describes the model: the card, the thresholds and ready timelines', () => {
    const info = new PromptFeedback(vocab, encoder().embed).info();
    expect(Object.keys(info.card.contents).length).toBeGreaterThan(0);
    expect(info.thresholds).toEqual(vocab.thresholds);
    expect(info.ready.length).toBeGreaterThan(0);
  });
});
