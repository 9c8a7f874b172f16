// Page objects, handed to the journeys as fixtures: `test('…', async ({ studio }) => …)`.
import { readFileSync } from 'node:fs';
import { readFile } from 'node:fs/promises';
import { expect, test as base, type Browser, type Download, type Locator, type Page } from '@playwright/test';

/** The studio's test hook (web/src/testHook.ts). */
interface AmdTestHook {
  frame(): number;
  playing(): boolean;
  joints(): number[];
  nFrames(): number;
  clipJoints(): number[];
  timeline(): { blocks: { prompt: string; durationS: number; seed: number }[]; modes: string[] };
  generating(): boolean;
  events(): { kind: 'segment' | 'done'; blocks: [number, number]; frames: number; at: number }[];
  atSegments(): { playing: boolean; frame: number; nFrames: number }[];
  exportPose(): number[];
}
declare global {
  interface Window {
    __amd?: AmdTestHook;
  }
}

export interface CanvasPixels {
  width: number;
  height: number;
  /** Distinct colours after dropping the 2 low bits of each channel (anti-aliasing noise). */
  distinctColours: number;
  /** Share of pixels in the most common colour. */
  dominantShare: number;
  /** Pixels of the left limbs' orange: proof that the body, not only the floor, was drawn. */
  orangePixels: number;
}

// With --disable-gpu Chromium composites in software and reads the WebGL canvas back every frame;
// ANGLE then reports that readback as a performance note. It comes from the browser's compositor,
// not from the page, and a GPU-backed browser never sends it.
const SOFTWARE_COMPOSITING_NOTE =
  /^\[\.WebGL-0x[0-9a-f]+\]GL Driver Message \(OpenGL, Performance, [A-Z_]+, High\): GPU stall due to ReadPixels/;

// Generation on this 2-core machine, model download included: generous, the journeys wait on events.
const GENERATION_TIMEOUT_MS = 90_000;

/** limits.json: the same file the studio and the backend read (no limit as a literal in a journey). */
export const LIMITS = JSON.parse(readFileSync(new URL('../limits.json', import.meta.url), 'utf8')) as {
  prompt: { max_code_points: number };
  blocks: { max: number };
  share_fragment_bytes: { encoded: number };
  motion: { precision_m: number };
};

export class StudioPage {
  /** Console errors and warnings (but the note above) and uncaught page errors, in order. */
  readonly problems: string[] = [];
  /** Content-Security-Policy violations the page reported (securitypolicyviolation events). */
  readonly cspViolations: string[] = [];
  readonly take: Locator;
  readonly playToggle: Locator;
  readonly scrub: Locator;
  readonly readout: Locator;
  readonly caption: Locator;
  readonly canvas: Locator;
  readonly credits: Locator;
  readonly addPrompt: Locator;
  readonly generateButton: Locator;
  readonly statusLine: Locator;
  readonly modelError: Locator;
  readonly studioMessage: Locator;
  readonly shareButton: Locator;
  readonly undo: Locator;
  private readonly setup: Promise<unknown>;

  constructor(readonly page: Page) {
    page.on('console', (message) => {
      if (message.type() === 'warning' && SOFTWARE_COMPOSITING_NOTE.test(message.text())) return;
      if (message.type() === 'error' || message.type() === 'warning') {
        this.problems.push(`console ${message.type()}: ${message.text()}`);
      }
    });
    page.on('pageerror', (error) => this.problems.push(`page error: ${error.message}`));
    this.setup = Promise.all([
      page.exposeFunction('__amdCsp', (text: string) => this.cspViolations.push(text)),
      page.addInitScript(() => {
        document.addEventListener('securitypolicyviolation', (e) => {
          const report = (window as unknown as { __amdCsp?: (t: string) => void }).__amdCsp;
          report?.(`${e.violatedDirective} ${e.blockedURI}`);
        });
      }),
    ]);
    this.take = page.getByRole('combobox', { name: 'Take' });
    this.playToggle = page.getByRole('button', { name: /^(Play|Pause)$/ });
    this.scrub = page.getByRole('slider', { name: 'Scrub' });
    this.readout = page.getByTestId('readout');
    this.caption = page.getByTestId('caption');
    this.canvas = page.locator('.viewer canvas');
    this.credits = page.getByRole('contentinfo');
    this.addPrompt = page.getByRole('button', { name: 'Add prompt' });
    this.generateButton = page.getByRole('button', { name: 'Generate', exact: true });
    this.statusLine = page.getByTestId('status-line');
    this.modelError = page.getByTestId('model-error');
    this.studioMessage = page.getByTestId('studio-message');
    this.shareButton = page.getByRole('button', { name: 'Share', exact: true });
    this.undo = page.getByRole('button', { name: 'Undo', exact: true });
  }

  /** Opens the studio (or a link into it) and waits until something is loaded into the viewer. */
  async open(path = '/'): Promise<void> {
    await this.setup;
    await this.page.goto(path);
    await expect(this.canvas).toBeVisible();
    await this.page.waitForFunction(() => (window.__amd?.nFrames() ?? 0) > 0);
  }

  prompt(n: number): Locator {
    return this.page.getByRole('textbox', { name: `Prompt ${n}`, exact: true });
  }
  seam(n: number): Locator {
    return this.page.getByRole('combobox', { name: `Transition ${n} to ${n + 1}` });
  }
  block(n: number): Locator {
    return this.page.getByTestId(`block-${n}`);
  }
  reroll(n: number): Locator {
    return this.page.getByRole('button', { name: `Re-roll block ${n}` });
  }
  durationReadout(n: number): Locator {
    return this.page.getByTestId(`duration-readout-${n}`);
  }

  /** Adds one block per prompt and waits until each has the duration network's suggestion. */
  async buildTimeline(prompts: readonly string[]): Promise<void> {
    for (const [i, text] of prompts.entries()) {
      await this.addPrompt.click();
      await this.prompt(i + 1).fill(text);
    }
    await this.waitForModel();
    await expect(this.generateButton).toBeEnabled();
    for (let n = 1; n <= prompts.length; n++) {
      await expect(this.durationReadout(n)).toContainText('(suggested)', { timeout: GENERATION_TIMEOUT_MS });
    }
  }

  /** Waits until the model is loaded (the status line says "Ready." until a clip is made). */
  async waitForModel(): Promise<void> {
    await expect(this.statusLine).toHaveText(/^Ready\.|s of motion in/, { timeout: GENERATION_TIMEOUT_MS });
  }

  /** Clicks Generate (or runs `start`) and waits until a new clip is complete; returns its joints. */
  async generate(start: () => Promise<void> = () => this.generateButton.click()): Promise<number[]> {
    const done = await this.doneCount();
    await start();
    await this.page.waitForFunction(
      (before) => (window.__amd?.events().filter((e) => e.kind === 'done').length ?? 0) > before,
      done,
      { timeout: GENERATION_TIMEOUT_MS },
    );
    await expect(this.statusLine).toHaveText(/ s of motion in [\d.]+ s \((browser|server), \d+ threads?\)/);
    return this.clipJoints();
  }

  doneCount(): Promise<number> {
    return this.page.evaluate(() => window.__amd?.events().filter((e) => e.kind === 'done').length ?? 0);
  }
  events(): Promise<ReturnType<AmdTestHook['events']>> {
    return this.page.evaluate(() => window.__amd?.events() ?? []);
  }
  atSegments(): Promise<ReturnType<AmdTestHook['atSegments']>> {
    return this.page.evaluate(() => window.__amd?.atSegments() ?? []);
  }
  frame(): Promise<number> {
    return this.page.evaluate(() => window.__amd?.frame() ?? -1);
  }
  playing(): Promise<boolean> {
    return this.page.evaluate(() => window.__amd?.playing() ?? false);
  }
  nFrames(): Promise<number> {
    return this.page.evaluate(() => window.__amd?.nFrames() ?? 0);
  }
  joints(): Promise<number[]> {
    return this.page.evaluate(() => window.__amd?.joints() ?? []);
  }
  clipJoints(): Promise<number[]> {
    return this.page.evaluate(() => window.__amd?.clipJoints() ?? []);
  }
  exportPose(): Promise<number[]> {
    return this.page.evaluate(() => window.__amd?.exportPose() ?? []);
  }
  timeline(): Promise<ReturnType<AmdTestHook['timeline']>> {
    return this.page.evaluate(() => window.__amd?.timeline() ?? { blocks: [], modes: [] });
  }

  /** Clicks `button` and returns the file it downloads. */
  async download(button: Locator): Promise<{ name: string; bytes: Buffer }> {
    const downloaded: Promise<Download> = this.page.waitForEvent('download');
    await button.click();
    const file = await downloaded;
    const path = await file.path();
    return { name: file.suggestedFilename(), bytes: await readFile(path) };
  }

  /** Shares the timeline and returns the fragment link. */
  async share(): Promise<string> {
    await this.shareButton.click();
    const link = this.page.getByRole('textbox', { name: 'Share link' });
    await expect(link).toHaveValue(/#s=1\./);
    return link.inputValue();
  }

  /** Takes focus off the controls, so that keys go to the page's shortcuts. */
  async blur(): Promise<void> {
    await this.page.evaluate(() => {
      if (document.activeElement instanceof HTMLElement) document.activeElement.blur();
    });
  }

  /** Reads back what the WebGL canvas shows (a screenshot of it, decoded in the page). */
  async canvasPixels(): Promise<CanvasPixels> {
    const png = await this.canvas.screenshot();
    return this.page.evaluate(async (bytes) => {
      const bitmap = await createImageBitmap(new Blob([new Uint8Array(bytes)], { type: 'image/png' }));
      const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
      const context = canvas.getContext('2d');
      if (context === null) throw new Error('no 2d context');
      context.drawImage(bitmap, 0, 0);
      const { data } = context.getImageData(0, 0, bitmap.width, bitmap.height);
      const counts = new Map<number, number>();
      let orange = 0;
      for (let i = 0; i < data.length; i += 4) {
        const r = data[i];
        const g = data[i + 1];
        const b = data[i + 2];
        const key = ((r >> 2) << 12) | ((g >> 2) << 6) | (b >> 2);
        counts.set(key, (counts.get(key) ?? 0) + 1);
        if (r > 150 && r - b > 90 && g > b && r > g) orange++;
      }
      const pixels = data.length / 4;
      return {
        width: bitmap.width,
        height: bitmap.height,
        distinctColours: counts.size,
        dominantShare: Math.max(...counts.values()) / pixels,
        orangePixels: orange,
      };
    }, Array.from(png));
  }
}

/** Largest absolute difference between two equally long arrays (metres, for joints). */
export function maxAbsDiff(a: readonly number[], b: readonly number[]): number {
  expect(a.length).toBe(b.length);
  let worst = 0;
  for (let i = 0; i < a.length; i++) worst = Math.max(worst, Math.abs(a[i] - b[i]));
  return worst;
}

/** A second, fresh browser context (no storage, no cache): "a fresh browser". */
export async function freshStudio(browser: Browser, baseURL: string | undefined): Promise<StudioPage> {
  const context = await browser.newContext({ viewport: { width: 1280, height: 720 }, baseURL });
  return new StudioPage(await context.newPage());
}

export const test = base.extend<{ studio: StudioPage }>({
  studio: async ({ page }, use) => {
    await use(new StudioPage(page));
  },
});

export { expect };
