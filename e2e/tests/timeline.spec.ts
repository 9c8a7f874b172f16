import { expect, maxAbsDiff, test } from '../fixtures';

const PROMPTS = ['a person walks forward', 'a person jumps up and down', 'a person sits down on a chair'];
const VALUES_PER_FRAME = 22 * 3;

// Five generations and a model download on a shared 2-core machine.
test.setTimeout(240_000);

/** Frames of each block: round(duration_s × 20), as the contract fixes it. */
function blockFrames(timeline: { blocks: { durationS: number }[] }): number[] {
  return timeline.blocks.map((b) => Math.round(b.durationS * 20));
}

test('a 3-prompt timeline generates in the browser, streams, re-rolls, switches seams and survives a reload', async ({
  studio,
  page,
}) => {
  let first: number[] = [];
  let frames: number[] = [];

  await test.step('builds the timeline, cross-origin isolated', async () => {
    await studio.open();
    expect(await page.evaluate(() => crossOriginIsolated)).toBe(true);
    await studio.buildTimeline(PROMPTS);
    await expect(studio.seam(1)).toHaveValue('AMD');
    await expect(studio.seam(2)).toHaveValue('AMD');
    frames = blockFrames(await studio.timeline());
  });

  await test.step('generates in the browser; the first segment plays before the last is done', async () => {
    first = await studio.generate();
    expect(first).toHaveLength(frames.reduce((a, b) => a + b, 0) * VALUES_PER_FRAME);
    await expect(studio.statusLine).toHaveText(
      /^\d+\.\d s of motion in \d+\.\d\d s \(browser, \d+ threads?\)$/,
    );
    // One update per block; when the last arrived, the first two were already in the view and playing.
    const seen = await studio.atSegments();
    expect(seen).toHaveLength(3);
    expect(seen[2]).toMatchObject({ playing: true, nFrames: frames[0] + frames[1] });
    const events = await studio.events();
    expect(events.map((e) => e.kind)).toEqual(['segment', 'segment', 'segment', 'done']);
    expect(await studio.playing()).toBe(true);
    await expect(studio.caption).not.toBeEmpty();
    // The playing block is highlighted; each seam has its jerk and foot-skate readout.
    await expect(page.locator('li.block[aria-current="true"]')).toHaveCount(1);
    await expect(page.getByTestId('seam-readout-1')).toHaveText(/^jerk \d+\.\d{3}.* skate \d+%/);
    await expect(page.getByTestId('seam-readout-2')).toHaveText(/^jerk \d+\.\d{3}/);
  });

  let rerolled: number[] = [];
  await test.step('re-rolling the middle block regenerates it and after, keeping the first exactly', async () => {
    const seedBefore = (await studio.timeline()).blocks[1].seed;
    rerolled = await studio.generate(() => studio.reroll(2).click());
    expect((await studio.timeline()).blocks[1].seed).not.toBe(seedBefore);
    const head = frames[0] * VALUES_PER_FRAME;
    expect(rerolled.slice(0, head)).toEqual(first.slice(0, head));
    expect(maxAbsDiff(rerolled.slice(head), first.slice(head))).toBeGreaterThan(1e-3);
    expect((await studio.events()).at(-1)?.blocks).toEqual([1, 2]);
  });

  await test.step('switching seam 1 to I and back to AMD', async () => {
    await studio.seam(1).selectOption('I');
    const withI = await studio.generate();
    expect(maxAbsDiff(withI, rerolled)).toBeGreaterThan(1e-3);
    await studio.seam(1).selectOption('AMD');
    const back = await studio.generate();
    // The same prompts, seeds and modes again: the same clip.
    expect(maxAbsDiff(back, rerolled)).toBeLessThan(1e-5);
  });

  await test.step('a reload brings the timeline back', async () => {
    const before = await studio.timeline();
    await page.reload();
    await studio.open();
    for (const [i, text] of PROMPTS.entries()) await expect(studio.prompt(i + 1)).toHaveValue(text);
    await expect(studio.seam(1)).toHaveValue('AMD');
    expect(await studio.timeline()).toEqual(before);
  });

  expect(studio.problems).toEqual([]);
  expect(studio.cspViolations).toEqual([]);
});

test('the status line of a 4-prompt timeline generated in the browser', async ({ studio }) => {
  await studio.open();
  await studio.buildTimeline([...PROMPTS, 'a person waves goodbye']);
  await studio.generate();
  const line = await studio.statusLine.textContent();
  expect(line).toMatch(/^\d+\.\d s of motion in \d+\.\d\d s \(browser, \d+ threads?\)$/);
  // For the closing note: the figure measured in headless Chromium on this machine.
  console.log(`4-prompt timeline: ${line ?? ''}`);
  expect(studio.problems).toEqual([]);
});
