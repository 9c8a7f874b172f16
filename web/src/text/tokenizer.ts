// The text encoder's tokenizer: BERT WordPiece from the model's own `tokenizer.json` (the file Python's
// `amd.text_encoder` loads), through @huggingface/tokenizers, a pure-JS port that gives the same ids as the
// Rust `tokenizers` (FACTS.md section 2; tokenizer.test.ts holds it to Python's ids). Two things it does not
// do, done here as Python's setup does them: it ignores the file's padding (we want none: padding to 128 is
// 12x slower, FACTS.md section 1) and it does NOT truncate, so ids are clipped to the file's
// `truncation.max_length` keeping the template's final [SEP], which is what Rust's LongestFirst truncation
// of one sequence under the [CLS] $A [SEP] template gives.
import { Tokenizer } from '@huggingface/tokenizers';

export class TokenizerFileError extends Error {
  override name = 'TokenizerFileError';
}

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

export class PromptTokenizer {
  readonly maxTokens: number;
  private readonly tokenizer: Tokenizer;
  private readonly sepId: number;

  /** `tokenizerJson` is the parsed tokenizer.json. */
  constructor(tokenizerJson: unknown) {
    if (!isRecord(tokenizerJson) || !isRecord(tokenizerJson['model'])) {
      throw new TokenizerFileError('tokenizer.json: expected an object with a "model"');
    }
    const model = tokenizerJson['model'];
    if (model['type'] !== 'WordPiece') {
      throw new TokenizerFileError(`tokenizer.json: model type ${String(model['type'])}, expected WordPiece`);
    }
    const truncation = tokenizerJson['truncation'];
    const maxLength = isRecord(truncation) ? truncation['max_length'] : undefined;
    if (typeof maxLength !== 'number' || !Number.isInteger(maxLength) || maxLength < 2) {
      throw new TokenizerFileError('tokenizer.json: truncation.max_length must be an integer >= 2');
    }
    this.maxTokens = maxLength;
    // The second argument is tokenizer_config.json; the library reads only remove_space and
    // do_lowercase_and_remove_accent from it, which this model's config does not set.
    this.tokenizer = new Tokenizer(tokenizerJson, {});
    const sep = this.tokenizer.token_to_id('[SEP]');
    if (sep === undefined) throw new TokenizerFileError('tokenizer.json: no [SEP] token');
    this.sepId = sep;
  }

  /** Token ids of one prompt: [CLS] … [SEP], at most maxTokens. */
  encode(text: string): number[] {
    const ids = this.tokenizer.encode(text).ids;
    if (ids.length <= this.maxTokens) return ids;
    const clipped = ids.slice(0, this.maxTokens - 1);
    clipped.push(this.sepId);
    return clipped;
  }
}
