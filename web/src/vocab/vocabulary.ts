// What the model knows (issue 8), in the page: the port of model_export/amd/vocabulary.py's `understand`
// over the model's vocabulary.json (card, int8 caption bank, calibrated thresholds). Held to the Python
// reference by testdata/vocabulary.json (vocabulary.test.ts). Pure: the worker runs it next to the text
// encoder; nothing here touches onnxruntime or the DOM.
//
// sim(prompt, caption) = (q . e) / 127 with q the caption's int8 row and e the prompt's unit embedding.
// Python sums in float32; here the dot is summed in float64 (an int8 times a float32 is exact in float64),
// which is at least as close to the true value: the two agree within the vectors' 1e-6.

export type Badge = 'known' | 'unsure' | 'unknown';

export interface ContentEntry {
  readonly takes: number;
  readonly minutes: number;
  readonly examples: readonly string[];
}

export interface StyleEntry {
  readonly takes: number;
  readonly minutes: number;
}

/** The card: contents and styles of the training split, with take counts, minutes and example captions. */
export interface VocabularyCard {
  readonly contents: Readonly<Record<string, ContentEntry>>;
  readonly styles: Readonly<Record<string, StyleEntry>>;
  readonly danceStyles: readonly string[];
}

export interface Vocabulary {
  readonly card: VocabularyCard;
  readonly thresholds: { readonly unknown: number; readonly known: number };
  readonly nearest: number;
  readonly vote: number;
  readonly captions: readonly string[];
  readonly contentNames: readonly string[];
  readonly styleNames: readonly string[];
  /** Per caption: an index into contentNames / styleNames. */
  readonly content: readonly number[];
  readonly style: readonly number[];
  readonly dim: number;
  /** captions × dim, row-major. */
  readonly bank: Int8Array;
}

export interface Nearest {
  readonly caption: string;
  readonly similarity: number;
}

/** What the model makes of one prompt: amd.vocabulary.understand's result, field for field. */
export interface Understanding {
  readonly nearest: readonly Nearest[];
  readonly content: string;
  readonly style: string;
  readonly similarity: number;
  readonly badge: Badge;
}

export class VocabularyError extends Error {}

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

function bad(what: string): never {
  throw new VocabularyError(`vocabulary.json: ${what}`);
}

function num(v: unknown, what: string): number {
  if (typeof v !== 'number' || !Number.isFinite(v)) bad(`${what} must be a number`);
  return v;
}

function whole(v: unknown, what: string): number {
  if (typeof v !== 'number' || !Number.isInteger(v) || v < 1) bad(`${what} must be a positive integer`);
  return v;
}

function strings(v: unknown, what: string): string[] {
  if (!Array.isArray(v) || !v.every((s) => typeof s === 'string')) bad(`${what} must be strings`);
  return v;
}

function indices(v: unknown, n: number, bound: number, what: string): number[] {
  if (!Array.isArray(v) || v.length !== n) bad(`${what} must have ${n} entries`);
  for (const i of v)
    if (!Number.isInteger(i) || i < 0 || i >= bound) bad(`${what} has an index out of range`);
  return v as number[];
}

function decodeBase64(text: string): Int8Array {
  let binary: string;
  try {
    binary = atob(text);
  } catch {
    bad('bank.int8_base64 is not base64');
  }
  const out = new Int8Array(binary.length);
  for (let i = 0; i < binary.length; i++) out[i] = (binary.charCodeAt(i) << 24) >> 24;
  return out;
}

function parseCard(v: unknown): VocabularyCard {
  if (!isRecord(v) || !isRecord(v['contents']) || !isRecord(v['styles']))
    bad('card needs contents and styles');
  const contents: Record<string, ContentEntry> = {};
  for (const [name, c] of Object.entries(v['contents'])) {
    if (!isRecord(c)) bad(`card.contents.${name} must be an object`);
    contents[name] = {
      takes: whole(c['takes'], `card.contents.${name}.takes`),
      minutes: num(c['minutes'], `card.contents.${name}.minutes`),
      examples: strings(c['examples'], `card.contents.${name}.examples`),
    };
  }
  const styles: Record<string, StyleEntry> = {};
  for (const [name, s] of Object.entries(v['styles'])) {
    if (!isRecord(s)) bad(`card.styles.${name} must be an object`);
    styles[name] = {
      takes: whole(s['takes'], `card.styles.${name}.takes`),
      minutes: num(s['minutes'], `card.styles.${name}.minutes`),
    };
  }
  return { contents, styles, danceStyles: strings(v['dance_styles'], 'card.dance_styles') };
}

/** Checks and decodes vocabulary.json (amd.vocabulary.build_vocabulary's document). */
export function parseVocabulary(data: unknown): Vocabulary {
  if (!isRecord(data)) bad('expected an object');
  const th = data['thresholds'];
  const bank = data['bank'];
  if (!isRecord(th)) bad('no thresholds');
  if (!isRecord(bank)) bad('no bank');
  const captions = strings(bank['captions'], 'bank.captions');
  if (captions.length === 0) bad('the bank holds no caption');
  const contentNames = strings(bank['content_names'], 'bank.content_names');
  const styleNames = strings(bank['style_names'], 'bank.style_names');
  const dim = whole(bank['dim'], 'bank.dim');
  if (typeof bank['int8_base64'] !== 'string') bad('bank.int8_base64 must be a string');
  const q = decodeBase64(bank['int8_base64']);
  if (q.length !== captions.length * dim)
    bad(`the bank has ${q.length} values, expected ${captions.length * dim}`);
  const thresholds = {
    unknown: num(th['unknown'], 'thresholds.unknown'),
    known: num(th['known'], 'thresholds.known'),
  };
  if (thresholds.unknown > thresholds.known) bad('thresholds.unknown is above thresholds.known');
  return {
    card: parseCard(data['card']),
    thresholds,
    nearest: whole(data['nearest'], 'nearest'),
    vote: whole(data['vote'], 'vote'),
    captions,
    contentNames,
    styleNames,
    content: indices(bank['content'], captions.length, contentNames.length, 'bank.content'),
    style: indices(bank['style'], captions.length, styleNames.length, 'bank.style'),
    dim,
    bank: q,
  };
}

/** Cosine similarity of one prompt embedding to every bank caption, through the int8 bank. */
export function similarities(vocab: Vocabulary, embedding: ArrayLike<number>): Float64Array {
  const { dim, bank } = vocab;
  if (embedding.length !== dim)
    throw new RangeError(`embedding has ${embedding.length} values, expected ${dim}`);
  const n = vocab.captions.length;
  const e = Float64Array.from(embedding); // one monomorphic typed array for the inner loop
  const out = new Float64Array(n);
  for (let i = 0; i < n; i++) {
    let dot = 0;
    const row = i * dim;
    for (let k = 0; k < dim; k++) dot += bank[row + k] * e[k];
    out[i] = dot / 127;
  }
  return out;
}

/**
 * The `count` bank indices of highest similarity, highest first; ties keep bank order (the head of numpy's
 * stable argsort of -sims). A selection, not a sort of the whole bank: count is 10, the bank thousands.
 */
export function rankOrder(sims: Float64Array, count: number): number[] {
  const top: number[] = [];
  for (let i = 0; i < sims.length; i++) {
    const s = sims[i];
    if (top.length === count && s <= sims[top[count - 1]]) continue;
    let at = top.length;
    while (at > 0 && sims[top[at - 1]] < s) at--; // after every equal one: an earlier index stays ahead
    top.splice(at, 0, i);
    if (top.length > count) top.pop();
  }
  return top;
}

/** The manifest's "grounding": how a prompt's embedding is pulled toward the bank (Python GROUNDING). */
export interface Grounding {
  readonly nearest: number;
  readonly temperature: number;
  readonly keep: number;
}

/**
 * The embedding the networks see (Python `ground`): keep e + (1 - keep) m / |m|, normalised, where m is the
 * mean of the `nearest` bank captions of highest similarity s (int8 / 127, ties in bank order) weighted by
 * exp((s - s_max) / temperature).
 */
export function ground(vocab: Vocabulary, embedding: ArrayLike<number>, g: Grounding): Float32Array {
  const { dim, bank } = vocab;
  const sims = similarities(vocab, embedding);
  const order = rankOrder(sims, g.nearest);
  const m = new Float64Array(dim); // the weighted sum; its scale cancels in m / |m|
  for (const i of order) {
    const w = Math.exp((sims[i] - sims[order[0]]) / g.temperature);
    for (let k = 0; k < dim; k++) m[k] += (w * bank[i * dim + k]) / 127;
  }
  const mNorm = Math.hypot(...m);
  const out = new Float64Array(dim);
  for (let k = 0; k < dim; k++) out[k] = g.keep * embedding[k] + ((1 - g.keep) * m[k]) / mNorm;
  const norm = Math.hypot(...out);
  return Float32Array.from(out, (v) => v / norm);
}

export function badgeOf(similarity: number, thresholds: Vocabulary['thresholds']): Badge {
  return similarity >= thresholds.known ? 'known' : similarity < thresholds.unknown ? 'unknown' : 'unsure';
}

function round4(x: number): number {
  return Math.round(x * 1e4) / 1e4;
}

// The label with the most weight; on a tie the smallest index (Python: max over (votes, -index)).
function winner(votes: Map<number, number>): number {
  let best = -1;
  let bestVotes = -Infinity;
  for (const [k, v] of votes) {
    if (v > bestVotes || (v === bestVotes && k < best)) {
      best = k;
      bestVotes = v;
    }
  }
  return best;
}

/** Nearest captions, likely content and style (similarity-weighted vote of the `vote` nearest) and badge. */
export function understand(vocab: Vocabulary, embedding: ArrayLike<number>): Understanding {
  const sims = similarities(vocab, embedding);
  const order = rankOrder(sims, Math.max(vocab.vote, vocab.nearest));
  const votesC = new Map<number, number>();
  const votesS = new Map<number, number>();
  for (const i of order.slice(0, vocab.vote)) {
    const w = Math.max(sims[i], 0);
    votesC.set(vocab.content[i], (votesC.get(vocab.content[i]) ?? 0) + w);
    votesS.set(vocab.style[i], (votesS.get(vocab.style[i]) ?? 0) + w);
  }
  const best = sims[order[0]];
  return {
    nearest: order
      .slice(0, vocab.nearest)
      .map((i) => ({ caption: vocab.captions[i], similarity: round4(sims[i]) })),
    content: vocab.contentNames[winner(votesC)],
    style: vocab.styleNames[winner(votesS)],
    similarity: round4(best),
    badge: badgeOf(best, vocab.thresholds),
  };
}
