import { existsSync, readdirSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import ts from 'typescript';
import { describe, expect, it } from 'vitest';
import { LIMITS, LimitsError, parseLimits, type Limits } from './limits';
import { isClipId, isControlOrSurrogate, validateClip, validateSpec, ZS, type Violation } from './validator';

// Written by the Python reference (`amd vectors`, amd_server.spec_cases, from limits.json); read here, never
// edited. The same cases run through amd_server.spec.validate_spec and POST /api/clips in pytest (V1-V5, V7).
const VECTORS = new URL('../../../testdata/spec_vectors.json', import.meta.url);
const LIMITS_FILE = new URL('../../../limits.json', import.meta.url);
const SRC = new URL('../', import.meta.url);

interface Pair {
  pointer: string;
  code: string;
}
interface SpecCase {
  id: string;
  name: string;
  spec: unknown;
  errors: Pair[];
}
interface BodyCase {
  id: string;
  name: string;
  body?: string;
  body_hex?: string;
  status: number;
  code?: string;
  errors?: Pair[];
}
interface IdCase {
  id: string;
  name: string;
  clip_id: string;
  valid: boolean;
}
interface VectorFile {
  contract: string;
  spec_cases: SpecCase[];
  body_cases: BodyCase[];
  id_cases: IdCase[];
}

const vectors: VectorFile | null = existsSync(VECTORS)
  ? (JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile)
  : null;

/** The {pointer, code} set, as sorted "pointer code" strings (pointers never hold a space). */
function pairs(items: readonly (Pair | Violation)[]): string[] {
  return items.map((v) => `${v.pointer} ${v.code}`).sort();
}

/** Each pair once, as the Python collector guarantees; then the set. */
function expectSet(got: readonly Violation[], want: readonly Pair[]): void {
  expect(new Set(pairs(got)).size).toBe(got.length);
  expect(pairs(got)).toEqual(pairs(want));
}

/**
 * Body cases whose outcome is the server's JSON body parser's, which JSON.parse cannot reproduce: it accepts
 * duplicate members (last wins), nests without limit and reads any long digit string (as Infinity), where
 * the server answers 400 invalid_json. The studio parses only what it wrote itself; the server enforces these.
 */
const PARSER_ONLY: Readonly<Record<string, string>> = {
  'a 5000-digit integer': 'JSON.parse reads it as Infinity',
  '10 000-deep nesting': 'JSON.parse has no depth limit (json_max_depth is the server parser rule)',
  [`nesting ${LIMITS.json_max_depth + 1} deep`]: 'JSON.parse has no depth limit',
  [`nesting ${LIMITS.json_max_depth + 1} deep inside a clip`]: 'JSON.parse has no depth limit',
  'duplicate member at the root': 'JSON.parse keeps the last member',
  'duplicate member in a block': 'JSON.parse keeps the last member',
};

function smallSpec(prompt: unknown = 'a person walks forward'): Record<string, unknown> {
  return { version: 1, model: 'amd-test', blocks: [{ prompt, duration_s: 4, seed: 7 }], modes: [] };
}

describe('validateSpec and isClipId against the Python reference vectors', () => {
  if (vectors === null) {
    it('finds testdata/spec_vectors.json', () => {
      throw new Error(
        `${fileURLToPath(VECTORS)} is missing: the Python side writes it (\`amd vectors\`, ` +
          'amd_server.spec_cases); generate the test vectors, then rerun vitest',
      );
    });
    return;
  }

  it('holds the contract and cases of every V1-V5 test ID, valid and invalid', () => {
    expect(vectors.contract).toBe('backend/amd_server/spec.py');
    for (const id of ['V1', 'V2', 'V3', 'V4', 'V5']) {
      const cases = vectors.spec_cases.filter((c) => c.id === id);
      expect(
        cases.some((c) => c.errors.length > 0),
        id,
      ).toBe(true);
      if (id !== 'V1')
        expect(
          cases.some((c) => c.errors.length === 0),
          id,
        ).toBe(true);
    }
    expect(vectors.id_cases.some((c) => c.valid)).toBe(true);
    expect(vectors.id_cases.some((c) => !c.valid)).toBe(true);
  });

  it.each(vectors.spec_cases.map((c) => [`${c.id} ${c.name}`.slice(0, 100), c] as const))(
    'spec case %s',
    (_name, c) => {
      expectSet(validateSpec(c.spec, LIMITS), c.errors);
    },
  );

  it.each(vectors.id_cases.map((c) => [`${c.id} ${c.name}`, c] as const))('id case %s', (_name, c) => {
    expect(isClipId(c.clip_id)).toBe(c.valid);
  });

  // body_hex cases are bytes that are not UTF-8 text (a BOM, UTF-16, invalid, CESU-8 and overlong
  // sequences): they are about the server's byte decoding, which has no counterpart over a JS string.
  const textBodies = vectors.body_cases.filter((c) => c.body !== undefined && !(c.name in PARSER_ONLY));

  it('names, in PARSER_ONLY, only body cases that exist and that JSON.parse accepts', () => {
    for (const name of Object.keys(PARSER_ONLY)) {
      const c = vectors.body_cases.find((b) => b.name === name);
      expect(c?.code, name).toBe('invalid_json');
      expect(() => JSON.parse(c?.body ?? '') as unknown, name).not.toThrow();
    }
  });

  it.each(textBodies.map((c) => [`${c.id} ${c.name}`, c] as const))('body case %s', (_name, c) => {
    const text = c.body ?? '';
    if (c.code === 'invalid_json') {
      expect(() => JSON.parse(text) as unknown).toThrow(SyntaxError);
      return;
    }
    const got = validateClip(JSON.parse(text), LIMITS);
    expectSet(got, c.status === 201 ? [] : (c.errors ?? []));
    expect(c.status === 201 || c.code === 'validation_failed').toBe(true);
  });
});

describe('V7: the limits come from limits.json', () => {
  it('bundles the same limits the file holds', () => {
    expect(parseLimits(JSON.parse(readFileSync(LIMITS_FILE, 'utf8')))).toEqual(LIMITS);
  });

  it('moves with a temporary limits file: prompt max 10 accepts 10 characters and refuses 11', () => {
    const doc = JSON.parse(readFileSync(LIMITS_FILE, 'utf8')) as { prompt: { max_code_points: number } };
    doc.prompt.max_code_points = 10;
    const small = parseLimits(doc);
    expect(validateSpec(smallSpec('a'.repeat(10)), small)).toEqual([]);
    expect(validateSpec(smallSpec('a'.repeat(11)), small)).toEqual([
      { pointer: '/blocks/0/prompt', code: 'prompt_too_long' },
    ]);
    // The file's own limit still accepts 11.
    expect(validateSpec(smallSpec('a'.repeat(11)), LIMITS)).toEqual([]);
  });

  it('refuses a malformed limits file, naming the field', () => {
    const file = (): Record<string, unknown> =>
      JSON.parse(readFileSync(LIMITS_FILE, 'utf8')) as Record<string, unknown>;
    const typo = { ...file(), prompt: { min_code_points: 1, max_codepoints: 200 } };
    expect(() => parseLimits(typo)).toThrow(LimitsError);
    expect(() => parseLimits(typo)).toThrow('/prompt/max_codepoints');
    const asText = { ...file(), seed: { min: 0, max: '4294967295' } };
    expect(() => parseLimits(asText)).toThrow('/seed/max must be an integer');
    const missing = file();
    delete missing.clip_id;
    expect(() => parseLimits(missing)).toThrow('/clip_id must be present');
    expect(() => parseLimits([])).toThrow(LimitsError);
  });

  // As backend/tests/test_spec.py does for the server: numbers of limits.json that would not appear in code
  // by accident (small counts like 1, 3 or 16 could) are never a numeric literal in the studio's sources.
  it('has no limit as a numeric literal in web/src', () => {
    const values = new Set<number>();
    const walk = (v: unknown): void => {
      if (Array.isArray(v)) v.forEach(walk);
      else if (typeof v === 'object' && v !== null) Object.values(v).forEach(walk);
      else if (typeof v === 'number' && (v >= 100 || !Number.isInteger(v))) values.add(v);
    };
    walk(JSON.parse(readFileSync(LIMITS_FILE, 'utf8')));
    for (const v of [200, 9.8, 0.2, 2400, 65536, 2097152, 4294967295]) expect(values.has(v)).toBe(true);
    // 100 (music.onset_levels, the accent's Q) is also the percent and centimetre scale all over the studio,
    // so it is no distinctive value; music.test.ts checks that the quantiser reads Q from the file instead.
    expect(LIMITS.music.onset_levels).toBe(100);
    values.delete(100);

    // Numbers equal to a limit by coincidence, not limits: file (relative to web/src) and value.
    const notLimits = new Set([
      'core/noise.ts 4294967295', // the Philox word mask 0xffffffff, not the seed limit
      'core/sampler.ts 0.0001', // the DDPM schedule's beta_start, not motion.precision_m
      'viewer/Viewer.ts 0.000001', // a zero-length-bone epsilon, not duration_s.step_tolerance
      'core/timeline.ts 65536', // the noise segment base of F's inpainting pass, not a size limit
      'io/glbExport.ts 0.000001', // a degenerate-axis epsilon, not duration_s.step_tolerance
    ]);
    const sources = readdirSync(SRC, { recursive: true, encoding: 'utf8' })
      .map((p) => p.replaceAll('\\', '/'))
      .filter((p) => /\.tsx?$/.test(p) && !/\.(test|fixture)\.ts$/.test(p));
    expect(sources).toContain('core/validator.ts');
    const found: string[] = [];
    for (const path of sources) {
      const file = ts.createSourceFile(
        path,
        readFileSync(new URL(path, SRC), 'utf8'),
        ts.ScriptTarget.Latest,
      );
      const visit = (node: ts.Node): void => {
        if (ts.isNumericLiteral(node)) {
          const value = Number(node.text);
          const where = `${path} ${value}`;
          if (values.has(value) && !notLimits.has(where)) {
            const line = file.getLineAndCharacterOfPosition(node.getStart(file)).line + 1;
            found.push(`${path}:${line} ${node.getText(file)}`);
          }
        }
        ts.forEachChild(node, visit);
      };
      visit(file);
    }
    expect(found, 'limit literals: read them from limits.json through core/limits.ts').toEqual([]);
  });
});

describe('validateSpec behaviour pinned by the Python reference', () => {
  const at = '/blocks/0/prompt';
  const codeOf = (prompt: string): string[] => pairs(validateSpec(smallSpec(prompt), LIMITS));
  const max = LIMITS.prompt.max_code_points;

  it('trims exactly Unicode Zs, not what String.prototype.trim() trims', () => {
    const zs: number[] = [];
    for (let c = 0; c <= 0x10ffff; c += 1) {
      if (/^\p{Zs}$/u.test(String.fromCodePoint(c))) zs.push(c);
    }
    expect(Array.from(ZS, (ch) => ch.codePointAt(0))).toEqual(zs);
    // NBSP and the ideographic space are trimmed: the max plus padding is still valid.
    expect(codeOf(`\u00a0${'a'.repeat(max)}\u3000`)).toEqual([]);
    expect(codeOf('\u3000\u00a0')).toEqual([`${at} prompt_empty`]);
    // U+200B is not Zs: kept and counted (trim() would keep it too); U+FEFF would be stripped by trim().
    expect(codeOf('\u200b')).toEqual([]);
    expect(codeOf(`${'a'.repeat(max)}\u200b`)).toEqual([`${at} prompt_too_long`]);
    expect('\ufeff'.trim()).toBe('');
    expect(codeOf('\ufeff')).toEqual([]);
    expect(codeOf(`\ufeff${'a'.repeat(max)}`)).toEqual([`${at} prompt_too_long`]);
  });

  it('refuses exactly Cc and surrogate code points', () => {
    for (let c = 0; c <= 0xffff; c += 1) {
      const ch = String.fromCharCode(c);
      expect(isControlOrSurrogate(c), c.toString(16)).toBe(/^[\p{Cc}\p{Cs}]$/u.test(ch));
    }
  });

  it('counts code points, so an astral character given as a surrogate pair is one and valid', () => {
    expect(codeOf('\u{1f600}'.repeat(max))).toEqual([]);
    expect(codeOf('\ud83d\ude00')).toEqual([]);
    expect(codeOf('\ude00\ud83d')).toEqual([`${at} prompt_control_char`]);
  });

  it('treats 1.0 as an integer and booleans as no number', () => {
    const spec = smallSpec() as { version: unknown; blocks: Record<string, unknown>[] };
    spec.blocks[0].seed = 1.0;
    expect(validateSpec(spec, LIMITS)).toEqual([]);
    spec.blocks[0].seed = true;
    spec.blocks[0].duration_s = false;
    expect(pairs(validateSpec(spec, LIMITS))).toEqual(
      pairs([
        { pointer: '/blocks/0/duration_s', code: 'schema_violation' },
        { pointer: '/blocks/0/seed', code: 'schema_violation' },
      ]),
    );
  });

  it('reports missing and unknown members first, in Python order, and pointers never values', () => {
    const canary = 'zqCANARYx';
    const doc = {
      version: canary,
      model: 1,
      blocks: [{ prompt: `${canary}\t`, [canary]: 1 }],
      modes: [canary],
      [canary]: 2,
    };
    const got = validateSpec(doc, LIMITS);
    expect(got).toEqual<Violation[]>([
      { pointer: '', code: 'schema_violation' },
      { pointer: '/version', code: 'schema_violation' },
      { pointer: '/model', code: 'schema_violation' },
      { pointer: '/blocks/0/duration_s', code: 'schema_violation' },
      { pointer: '/blocks/0/seed', code: 'schema_violation' },
      { pointer: '/blocks/0', code: 'schema_violation' },
      { pointer: '/blocks/0/prompt', code: 'prompt_control_char' },
      { pointer: '/modes', code: 'schema_violation' },
      { pointer: '/modes/0', code: 'unknown_mode' },
    ]);
    expect(JSON.stringify(got)).not.toContain(canary);
  });

  // Not in the vectors (a gap to fill in spec_cases.py): blocks past the limit whose durations pass the total.
  it('does not sum the total when there are too many blocks', () => {
    const block = { prompt: 'walk', duration_s: LIMITS.duration_s.max, seed: 7 };
    const n = LIMITS.blocks.max + 1;
    expect(LIMITS.blocks.max * LIMITS.duration_s.max).toBeGreaterThan(LIMITS.total_motion_s.max);
    const spec = {
      ...smallSpec(),
      blocks: Array.from({ length: n }, () => block),
      modes: Array(n - 1).fill('J'),
    };
    expect(validateSpec(spec, LIMITS)).toEqual([{ pointer: '/blocks', code: 'too_many_blocks' }]);
    spec.blocks = spec.blocks.slice(1);
    spec.modes = spec.modes.slice(1);
    expect(validateSpec(spec, LIMITS)).toEqual([{ pointer: '/blocks', code: 'total_too_long' }]);
  });

  it('puts a prefix before every pointer, as validate_spec(doc, limits, at) does', () => {
    expect(validateSpec(smallSpec(''), LIMITS, '/spec')).toEqual([
      { pointer: '/spec/blocks/0/prompt', code: 'prompt_empty' },
    ]);
  });

  it('reads isClipId with the limits it is given', () => {
    const rule: Limits = { ...LIMITS, clip_id: { ...LIMITS.clip_id, length: 3, last_chars: 'A' } };
    expect(isClipId('-_A', rule)).toBe(true);
    expect(isClipId('-_Q', rule)).toBe(false);
    expect(isClipId('A'.repeat(LIMITS.clip_id.length), rule)).toBe(false);
  });
});
