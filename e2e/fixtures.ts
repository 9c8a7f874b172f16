// Page objects, handed to the journeys as fixtures: `test('…', async ({ studio }) => …)`.
import { expect, test as base, type Locator, type Page } from '@playwright/test';

/** The studio's test hook (web/src/testHook.ts). */
interface AmdTestHook {
  frame(): number;
  playing(): boolean;
  joints(): number[];
  nFrames(): number;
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

export class StudioPage {
  /** Console errors and warnings (but the note above) and uncaught page errors, in order. */
  readonly problems: string[] = [];
  readonly take: Locator;
  readonly playToggle: Locator;
  readonly scrub: Locator;
  readonly readout: Locator;
  readonly caption: Locator;
  readonly canvas: Locator;
  readonly credits: Locator;

  constructor(readonly page: Page) {
    page.on('console', (message) => {
      if (message.type() === 'warning' && SOFTWARE_COMPOSITING_NOTE.test(message.text())) return;
      if (message.type() === 'error' || message.type() === 'warning') {
        this.problems.push(`console ${message.type()}: ${message.text()}`);
      }
    });
    page.on('pageerror', (error) => this.problems.push(`page error: ${error.message}`));
    this.take = page.getByRole('combobox', { name: 'Take' });
    this.playToggle = page.getByRole('button', { name: /^(Play|Pause)$/ });
    this.scrub = page.getByRole('slider', { name: 'Scrub' });
    this.readout = page.getByTestId('readout');
    this.caption = page.getByTestId('caption');
    this.canvas = page.locator('.viewer canvas');
    this.credits = page.getByRole('contentinfo');
  }

  /** Opens the studio and waits until a take is loaded into the viewer. */
  async open(): Promise<void> {
    await this.page.goto('/');
    await expect(this.canvas).toBeVisible();
    await this.page.waitForFunction(() => (window.__amd?.nFrames() ?? 0) > 0);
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

export const test = base.extend<{ studio: StudioPage }>({
  studio: async ({ page }, use) => {
    await use(new StudioPage(page));
  },
});

export { expect };
