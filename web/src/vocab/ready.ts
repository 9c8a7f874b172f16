// Ready timelines for an empty studio (issue 8): a few that show what the model does well, made of the
// model's own training captions (its vocabulary bank), so every block is "known" for that model. Built from
// the vocabulary rather than written as literals: a model trained on other contents offers what it knows,
// and a timeline whose contents the model lacks is not offered at all.
import type { Vocabulary } from './vocabulary';

export interface ReadyTimeline {
  readonly title: string;
  readonly prompts: readonly string[];
}

// Styles that read clearly side by side, in the order they are tried for the comparison.
const COMPARED_STYLES = ['elderly', 'happy', 'proud', 'sad', 'tired', 'childish', 'neutral'];
const PLAIN_STYLE = 'neutral';
// Dance styles that differ most visibly, tried first.
const DANCE_STYLES = ['salsa', 'russian', 'lindy-hop', 'michael-jackson', 'modern', 'lambada'];

/** Bank captions of a content (and a style, if given), shortest first among those that name who moves
 * ("a person walks" before "walks"): the plainest full phrasing leads. */
function captionsOf(vocab: Vocabulary, content: string, style: string | null): string[] {
  const c = vocab.contentNames.indexOf(content);
  const s = style === null ? -1 : vocab.styleNames.indexOf(style);
  if (c < 0 || (style !== null && s < 0)) return [];
  const out: string[] = [];
  vocab.captions.forEach((caption, i) => {
    if (vocab.content[i] === c && (s < 0 || vocab.style[i] === s)) out.push(caption);
  });
  const terse = (t: string): number => (t.split(' ').length < 3 ? 1 : 0);
  return out.sort((a, b) => terse(a) - terse(b) || a.length - b.length);
}

/** One caption of `content`, in the plain style when the model has it. */
function plain(vocab: Vocabulary, content: string): string | null {
  return captionsOf(vocab, content, PLAIN_STYLE).at(0) ?? captionsOf(vocab, content, null).at(0) ?? null;
}

function stylesOf(vocab: Vocabulary, content: string): string[] {
  const c = vocab.contentNames.indexOf(content);
  const seen = new Set<number>();
  vocab.content.forEach((ci, i) => {
    if (ci === c) seen.add(vocab.style[i]);
  });
  return [...seen].map((s) => vocab.styleNames[s]);
}

function styleComparison(vocab: Vocabulary): ReadyTimeline | null {
  // Walking if the model walks in three styles, else the content it knows in the most styles.
  const counts = vocab.contentNames.map((name) => ({ name, styles: stylesOf(vocab, name) }));
  const walk = counts.find((c) => c.name === 'walk' && c.styles.length >= 3);
  const best = walk ?? counts.sort((a, b) => b.styles.length - a.styles.length).at(0);
  if (best === undefined || best.styles.length < 3) return null;
  const order = [...COMPARED_STYLES.filter((s) => best.styles.includes(s)), ...best.styles];
  const styles = [...new Set(order)].slice(0, 3);
  const prompts = styles.map((s) => captionsOf(vocab, best.name, s)[0]);
  const what = best.name === 'walk' ? 'One walk' : best.name.replaceAll('-', ' ');
  return { title: `${what} in three styles (${styles.join(', ')})`, prompts };
}

function sequence(
  vocab: Vocabulary,
  title: string,
  contents: readonly (readonly string[])[],
): ReadyTimeline | null {
  // Each step names alternatives, the first the model knows is used; a missing step drops the timeline.
  const prompts: string[] = [];
  for (const alternatives of contents) {
    const found = alternatives.map((c) => plain(vocab, c)).find((p): p is string => p !== null);
    if (found === undefined) return null;
    prompts.push(found);
  }
  return { title, prompts };
}

function dance(vocab: Vocabulary): ReadyTimeline | null {
  const known = vocab.card.danceStyles.filter((s) => s !== PLAIN_STYLE);
  const styles = [...new Set([...DANCE_STYLES.filter((s) => known.includes(s)), ...known])];
  const prompts = styles
    .map((s) => captionsOf(vocab, 'dance', s).at(0))
    .filter((p): p is string => p !== undefined)
    .slice(0, 2);
  if (prompts.length < 2) return null;
  return { title: 'A dance that changes style', prompts };
}

/** The ready timelines this model can offer, each a list of prompts (one block each). */
export function readyTimelines(vocab: Vocabulary): ReadyTimeline[] {
  const all = [
    sequence(vocab, 'A walk that turns and waves', [
      ['walk'],
      ['walk-turn-left', 'walk-turn-right'],
      ['wave-right-hand', 'wave-both-hands', 'wave-left-hand'],
    ]),
    styleComparison(vocab),
    dance(vocab),
  ];
  return all.filter((r): r is ReadyTimeline => r !== null);
}
