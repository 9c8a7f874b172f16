// Prompt feedback as the worker computes it: the prompt through the same int8 text encoder the generation
// uses (models.ts PromptEmbedder), then `understand` against the model's vocabulary. Free of worker globals
// (tested in Node); worker.ts answers the protocol's "understand" and "vocabulary" requests with it.
import { LIMITS } from '../core/limits';
import { promptCode } from '../core/validator';
import { readyTimelines, type ReadyTimeline } from './ready';
import { understand, type Understanding, type Vocabulary, type VocabularyCard } from './vocabulary';

/** What the studio shows about the model as a whole: the card, the thresholds, the ready timelines. */
export interface VocabularyInfo {
  readonly card: VocabularyCard;
  readonly thresholds: Vocabulary['thresholds'];
  readonly ready: readonly ReadyTimeline[];
}

export type Embed = (text: string) => Promise<Float32Array>;

// Feedback runs on every pause in typing; the same prompts come back (undo, a block duplicated), and an
// answer is a few hundred bytes.
const KEPT_ANSWERS = 128;

export class PromptFeedback {
  private readonly answers = new Map<string, Understanding>();

  constructor(
    readonly vocabulary: Vocabulary,
    private readonly embed: Embed,
  ) {}

  /**
   * What the model makes of a prompt the validator accepts. Throws on an invalid prompt (the page shows the
   * validator's message instead) and when the encoder fails: no answer rather than a wrong one.
   */
  async understand(prompt: string): Promise<Understanding> {
    const code = promptCode(prompt, LIMITS);
    if (code !== null) throw new RangeError(`the prompt is not valid (${code})`);
    const kept = this.answers.get(prompt);
    if (kept !== undefined) return kept;
    const u = understand(this.vocabulary, await this.embed(prompt));
    this.answers.set(prompt, u);
    for (const key of this.answers.keys()) {
      if (this.answers.size <= KEPT_ANSWERS) break;
      this.answers.delete(key); // insertion order: the oldest go first
    }
    return u;
  }

  info(): VocabularyInfo {
    const v = this.vocabulary;
    return { card: v.card, thresholds: v.thresholds, ready: readyTimelines(v) };
  }
}
