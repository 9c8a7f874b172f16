// Prompt embeddings: all-MiniLM-L6-v2 (int8 ONNX) in onnxruntime-web, pooled as Python's
// `amd.text_encoder.TextEncoder` pools: the mean of last_hidden_state over the attention mask, then L2
// normalisation (FACTS.md section 1). One prompt per run, so there is no padding and the mask is all ones;
// the mean is still taken over the mask so a batched caller gets the same vectors.
import { Tensor, type InferenceSession } from 'onnxruntime-web/wasm';
import type { PromptTokenizer } from './tokenizer';

export const EMBEDDING_DIM = 384;

function int64(values: readonly number[], dims: readonly number[]): Tensor {
  return new Tensor(
    'int64',
    BigInt64Array.from(values, (v) => BigInt(v)),
    dims,
  );
}

/** Masked mean over the sequence of a [1, n, d] hidden state, then L2-normalised; float64 accumulation. */
export function meanPoolNormalize(
  hidden: Float32Array,
  mask: readonly number[],
  dim: number = EMBEDDING_DIM,
): Float32Array {
  const n = mask.length;
  if (hidden.length !== n * dim)
    throw new RangeError(`hidden has ${hidden.length} values, expected ${n * dim}`);
  const sum = new Float64Array(dim);
  let count = 0;
  for (let i = 0; i < n; i++) {
    if (mask[i] === 0) continue;
    count += 1;
    for (let k = 0; k < dim; k++) sum[k] += hidden[i * dim + k];
  }
  if (count === 0) throw new RangeError('the attention mask selects no token');
  let norm = 0;
  for (let k = 0; k < dim; k++) {
    sum[k] /= count;
    norm += sum[k] * sum[k];
  }
  norm = Math.sqrt(norm);
  const out = new Float32Array(dim);
  for (let k = 0; k < dim; k++) out[k] = sum[k] / norm;
  return out;
}

export class PromptEmbedder {
  constructor(
    private readonly session: InferenceSession,
    private readonly tokenizer: PromptTokenizer,
  ) {}

  /** A unit 384-d vector for one prompt (the caller has checked it is not empty). */
  async embed(text: string): Promise<Float32Array> {
    const ids = this.tokenizer.encode(text);
    const mask = ids.map(() => 1);
    const dims = [1, ids.length];
    const out = await this.session.run({
      input_ids: int64(ids, dims),
      attention_mask: int64(mask, dims),
      token_type_ids: int64(
        ids.map(() => 0),
        dims,
      ),
    });
    const hidden = out['last_hidden_state'] as Tensor | undefined; // absent if the file is another model
    if (hidden === undefined || hidden.type !== 'float32') {
      throw new Error('text encoder: no float32 last_hidden_state output');
    }
    return meanPoolNormalize(hidden.data as Float32Array, mask);
  }
}
