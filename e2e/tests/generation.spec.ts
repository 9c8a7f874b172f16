// Generation in the page, through the generator's own test hook (web/src/gen/testHook.ts,
// `window.__amdGen`), with whatever model `amd serve` runs (the tiny random-weight model in `npm test`):
// a timeline generated in the browser streams its segments, matches the Python reference (`amd generate` on
// the same model directory) and the server (POST /api/generate) within 1 mm, and a model file that is
// missing or damaged gives a typed, retryable error, not a crash.
import { execFileSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { expect, test, type Page } from '@playwright/test';

interface SpecBlock {
  prompt: string;
  duration_s: number;
  seed: number;
}
interface Spec {
  version: 1;
  model: string;
  blocks: SpecBlock[];
  modes: string[];
}
interface GenResult {
  frames: number;
  fps: number;
  joints: number[];
  segments: { prompt: string; start: number; end: number }[];
  status: string;
  timing: { motionS: number; wallS: number; backend: string; threads: number; perSegmentS: number[] };
  segmentTimes: { at: number; frames: number; blocks: [number, number] }[];
  doneAt: number;
}
interface LoadFailure {
  code: string;
  file: string | null;
  retryable: boolean;
  message: string;
}
interface AmdGenTestHook {
  load(): Promise<{
    info: { version: string };
    progress: { loadedMB: number; totalMB: number; fromCache: boolean }[];
  }>;
  loadError(): Promise<LoadFailure | null>;
  generate(spec: Spec, backend?: 'browser' | 'server'): Promise<GenResult>;
  reset(): void;
}
declare global {
  interface Window {
    // Present once the app has loaded (openStudio waits for it).
    __amdGen: AmdGenTestHook;
  }
}

const PROMPTS = [
  'a person walks forward',
  'then turns left and waves',
  'a person jumps on the spot',
  'the person sits down slowly',
];

/** Blocks of about 6 s (4 × 6.2 = 24.8 s of motion for four prompts, the status line's example size). */
function spec(model: string, n: number, modes?: string[]): Spec {
  return {
    version: 1,
    model,
    blocks: PROMPTS.slice(0, n).map((prompt, i) => ({ prompt, duration_s: 6.2, seed: 11 + i })),
    modes: modes ?? Array.from({ length: n - 1 }, () => 'AMD'),
  };
}

async function openStudio(page: Page): Promise<void> {
  await page.goto('/');
  await page.waitForFunction(() => '__amdGen' in window);
  expect(await page.evaluate(() => crossOriginIsolated)).toBe(true);
}

async function loadModel(page: Page): Promise<string> {
  const { info, progress } = await page.evaluate(() => window.__amdGen.load());
  const last = progress.at(-1);
  expect(last?.loadedMB).toBeCloseTo(last?.totalMB ?? -1, 6);
  return info.version;
}

const root = fileURLToPath(new URL('../../', import.meta.url));

/** The model directory the server runs (the same choice as playwright.config.ts), or its default. */
function servedModelDir(): string | null {
  if (process.env['AMD_MODEL_DIR'] !== undefined) return process.env['AMD_MODEL_DIR'];
  const current = `${root}.cache/tiny-model/current.json`;
  if (!existsSync(current)) return null;
  const { version } = JSON.parse(readFileSync(current, 'utf8')) as { version: string };
  return `${root}.cache/tiny-model/${version}`;
}

/** `amd generate` (the Python reference, onnxruntime on the CPU) of a spec whose blocks share one seed. */
function pythonClip(s: Spec): { joints: number[][][]; segments: GenResult['segments'] } {
  const out = join(mkdtempSync(join(tmpdir(), 'amd-gen-')), 'clip.json');
  const model = servedModelDir();
  const args = [
    'generate',
    '--out',
    out,
    '--seed',
    String(s.blocks[0].seed),
    ...(model ? ['--model', model] : []),
  ];
  for (const b of s.blocks) args.push('--prompt', b.prompt, '--seconds', String(b.duration_s));
  for (const m of s.modes) args.push('--mode', m);
  execFileSync(`${root}.venv/bin/amd`, args, { cwd: root, stdio: 'pipe' });
  return JSON.parse(readFileSync(out, 'utf8')) as { joints: number[][][]; segments: GenResult['segments'] };
}

function maxAbsDiff(a: readonly number[], b: readonly number[]): number {
  expect(a.length).toBe(b.length);
  let worst = 0;
  for (let k = 0; k < a.length; k++) worst = Math.max(worst, Math.abs(a[k] - b[k]));
  return worst;
}

test('a 3-block timeline is generated in the browser, the first segment arriving before the last', async ({
  page,
}) => {
  await openStudio(page);
  const model = await loadModel(page);
  const result = await page.evaluate((s) => window.__amdGen.generate(s), spec(model, 3, ['AMD', 'I']));

  expect(result.frames).toBe(3 * 124);
  expect(result.joints).toHaveLength(result.frames * 22 * 3);
  expect(result.joints.every((v) => Number.isFinite(v))).toBe(true);
  expect(result.segments.map((s) => [s.start, s.end])).toEqual([
    [0, 124],
    [124, 248],
    [248, 372],
  ]);
  expect(result.segmentTimes.map((s) => s.blocks)).toEqual([
    [0, 0],
    [1, 1],
    [2, 2],
  ]);
  const [first, , last] = result.segmentTimes;
  expect(first.frames).toBe(124);
  expect(first.at).toBeLessThan(last.at);
  expect(last.at).toBeLessThanOrEqual(result.doneAt);
  expect(result.timing.backend).toBe('browser');
  expect(result.timing.threads).toBe(Math.min(4, await page.evaluate(() => navigator.hardwareConcurrency)));
  expect(result.status).toMatch(/^18\.6 s of motion in \d+\.\d\d s \(browser, \d threads?\)$/);
});

test('the browser gives the joints of the Python reference (amd generate) for the same spec, within 1 mm', async ({
  page,
}) => {
  await openStudio(page);
  const model = await loadModel(page);
  // `amd generate` gives every block the same seed (the noise key also holds the block index).
  const s = spec(model, 3, ['AMD', 'F']);
  s.blocks.forEach((b) => (b.seed = 5));
  const browser = await page.evaluate((x) => window.__amdGen.generate(x), s);
  const reference = pythonClip(s);
  const frames = (x: GenResult['segments']) => x.map(({ prompt, start, end }) => ({ prompt, start, end }));
  expect(frames(reference.segments)).toEqual(frames(browser.segments));
  const worst = maxAbsDiff(browser.joints, reference.joints.flat(2));
  console.log(`browser vs amd generate: largest joint difference ${(worst * 1000).toFixed(4)} mm`);
  expect(worst).toBeLessThanOrEqual(1e-3);
});

test('server generation (POST /api/generate) gives the browser joints for the same spec, within 1 mm', async ({
  page,
  request,
}) => {
  await openStudio(page);
  const model = await loadModel(page);
  const s = spec(model, 3, ['I', 'AMD']);
  const browser = await page.evaluate((x) => window.__amdGen.generate(x, 'browser'), s);
  // Through the studio's server backend, and as plain HTTP.
  const server = await page.evaluate((x) => window.__amdGen.generate(x, 'server'), s);
  expect(server.timing.backend).toBe('server');
  expect(server.status).toMatch(/^18\.6 s of motion in \d+\.\d\d s \(server, \d threads?\)$/);
  const direct = await request.post('/api/generate', { data: s });
  expect(direct.status()).toBe(200);
  const body = (await direct.json()) as { joints: number[][][] };
  const worst = maxAbsDiff(browser.joints, body.joints.flat(2));
  console.log(`browser vs POST /api/generate: largest joint difference ${(worst * 1000).toFixed(4)} mm`);
  expect(worst).toBeLessThanOrEqual(1e-3);
  expect(maxAbsDiff(server.joints, body.joints.flat(2))).toBeLessThanOrEqual(1e-6);
});

test('a model file that is missing (404) is a typed, retryable error; loading again works', async ({
  page,
}) => {
  await page.route('**/models/*/duration.onnx', (route) => route.fulfill({ status: 404, body: 'not found' }));
  await openStudio(page);
  const failure = await page.evaluate(() => window.__amdGen.loadError());
  expect(failure).toMatchObject({ code: 'model_unavailable', file: 'duration.onnx', retryable: true });
  expect(failure?.message).toContain('404');

  await page.unroute('**/models/*/duration.onnx');
  expect(await page.evaluate(() => window.__amdGen.loadError())).toBeNull();
});

test('a model file with one flipped byte fails its sha384 check with a typed error; nothing bad is cached', async ({
  page,
}) => {
  await page.route('**/models/*/denoiser.onnx', async (route) => {
    const response = await route.fetch();
    const body = await response.body();
    body[Math.floor(body.length / 2)] ^= 0x01;
    await route.fulfill({ response, body });
  });
  await openStudio(page);
  const failure = await page.evaluate(() => window.__amdGen.loadError());
  expect(failure).toMatchObject({ code: 'model_integrity', file: 'denoiser.onnx', retryable: true });

  await page.unroute('**/models/*/denoiser.onnx');
  expect(await page.evaluate(() => window.__amdGen.loadError())).toBeNull();
  // A fresh generator (as after a reload) reads every file from Cache Storage and re-checks it.
  await page.evaluate(() => window.__amdGen.reset());
  const { progress } = await page.evaluate(() => window.__amdGen.load());
  expect(progress.length).toBeGreaterThan(0);
  expect(progress.every((p) => p.fromCache)).toBe(true);
});

test('status line of a 4-prompt timeline (browser)', async ({ page }) => {
  await openStudio(page);
  const model = await loadModel(page);
  const s = spec(model, 4);
  const first = await page.evaluate((x) => window.__amdGen.generate(x), s);
  const again = await page.evaluate((x) => window.__amdGen.generate(x), s);
  expect(again.joints).toEqual(first.joints); // same spec, same seeds: the same motion
  console.log(`4-prompt timeline, model ${model}: first run "${first.status}"; again "${again.status}"`);
  console.log(`  per segment (s): ${again.timing.perSegmentS.map((x) => x.toFixed(3)).join(', ')}`);
  expect(first.status).toMatch(/^24\.8 s of motion in \d+\.\d\d s \(browser, \d threads?\)$/);
});
