import { fileURLToPath } from 'node:url';
import { expect, test } from '../fixtures';

const screenshot = (name: string): string =>
  fileURLToPath(new URL(`../test-results/${name}`, import.meta.url));

test('the first page plays a take, scrubs to exact frames and switches takes', async ({ studio, page }) => {
  await test.step('loads cross-origin isolated, with the credits', async () => {
    await studio.open();
    expect(await page.evaluate(() => crossOriginIsolated)).toBe(true);
    await expect(studio.credits).toHaveText(
      'Motion data: Bandai-Namco-Research-Motiondataset (CC BY-NC 4.0) and the CMU Graphics Lab ' +
        'Motion Capture Database (mocap.cs.cmu.edu)',
    );
    await expect(studio.readout).toHaveText(/^Frame 0 \/ \d+ · 0\.00 s \/ \d+\.\d\d s$/);
    expect(await studio.joints()).toHaveLength(66);
  });

  await test.step('draws the skeleton on the canvas', async () => {
    const pixels = await studio.canvasPixels();
    expect(pixels.width).toBeGreaterThan(600);
    expect(pixels.distinctColours).toBeGreaterThan(50);
    expect(pixels.dominantShare).toBeLessThan(0.9);
    expect(pixels.orangePixels).toBeGreaterThan(200);
    await page.screenshot({ path: screenshot('first-page-1280x720.png') });
  });

  await test.step('Play advances the frame, Pause stops it', async () => {
    await expect(studio.playToggle).toHaveAccessibleName('Play');
    await studio.playToggle.click();
    await expect(studio.playToggle).toHaveAccessibleName('Pause');
    await expect.poll(() => studio.frame()).toBeGreaterThan(5);
    await expect(studio.readout).not.toHaveText(/^Frame 0 /);
    await studio.playToggle.click();
    await expect(studio.playToggle).toHaveAccessibleName('Play');
    const stopped = await studio.frame();
    await page.waitForTimeout(300);
    expect(await studio.frame()).toBe(stopped);
    await expect(studio.readout).toHaveText(new RegExp(`^Frame ${stopped} /`));
  });

  await test.step('scrubbing shows exactly the chosen frame', async () => {
    const last = (await studio.nFrames()) - 1;
    await studio.scrub.focus();
    await page.keyboard.press('Home');
    expect(await studio.frame()).toBe(0);
    const first = await studio.joints();
    for (let i = 0; i < 7; i++) await page.keyboard.press('ArrowRight');
    expect(await studio.frame()).toBe(7);
    await expect(studio.scrub).toHaveValue('7');
    await expect(studio.readout).toHaveText(/^Frame 7 \/ \d+ · 0\.35 s/);
    expect(await studio.joints()).not.toEqual(first);
    await page.keyboard.press('End');
    expect(await studio.frame()).toBe(last);

    // Dragging lands on whole frames: the slider, the readout and the pose agree.
    const box = await studio.scrub.boundingBox();
    if (box === null) throw new Error('scrub bar not laid out');
    await page.mouse.click(box.x + box.width * 0.4, box.y + box.height / 2);
    const value = Number(await studio.scrub.inputValue());
    expect(value).toBeGreaterThan(0);
    expect(value).toBeLessThan(last);
    expect(await studio.frame()).toBe(value);
    expect(await studio.playing()).toBe(false);
    await expect(studio.readout).toHaveText(new RegExp(`^Frame ${value} /`));
  });

  await test.step('space plays and pauses, arrows step one frame', async () => {
    await studio.blur();
    const before = await studio.frame();
    await page.keyboard.press('ArrowRight');
    expect(await studio.frame()).toBe(before + 1);
    await page.keyboard.press('ArrowLeft');
    expect(await studio.frame()).toBe(before);
    await page.keyboard.press('Space');
    expect(await studio.playing()).toBe(true);
    await page.keyboard.press('Space');
    expect(await studio.playing()).toBe(false);
  });

  await test.step('switching take changes the caption and starts it at frame 0', async () => {
    const caption = await studio.caption.textContent();
    const ids = await studio.take
      .locator('option')
      .evaluateAll((options) => options.map((o) => (o as HTMLOptionElement).value));
    expect(ids.length).toBeGreaterThan(1);
    await studio.take.selectOption(ids[1]);
    await expect(studio.caption).not.toHaveText(caption ?? '');
    await expect(studio.caption).not.toBeEmpty();
    expect(await studio.frame()).toBe(0);
    await expect(studio.readout).toHaveText(/^Frame 0 \//);
  });

  await test.step('fits a phone screen', async () => {
    await page.setViewportSize({ width: 390, height: 844 });
    await expect(studio.canvas).toBeVisible();
    await expect.poll(async () => (await studio.canvas.boundingBox())?.width).toBeLessThanOrEqual(390);
    for (const control of [studio.take, studio.playToggle, studio.scrub]) {
      const box = await control.boundingBox();
      expect(box?.x ?? -1).toBeGreaterThanOrEqual(0);
      expect((box?.x ?? 0) + (box?.width ?? 1000)).toBeLessThanOrEqual(390);
    }
    const scrollWidth = await page.evaluate(() => document.documentElement.scrollWidth);
    expect(scrollWidth).toBeLessThanOrEqual(390);
    await page.screenshot({ path: screenshot('first-page-390x844.png'), fullPage: true });
  });

  expect(studio.problems).toEqual([]);
});
