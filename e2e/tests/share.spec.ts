import { deflateSync } from 'node:zlib';
import { expect, freshStudio, LIMITS, maxAbsDiff, test } from '../fixtures';

// Two generations, two fresh browsers each downloading the model, on a shared 2-core machine.
test.setTimeout(240_000);

test('a share link reproduces the clip in a fresh browser, a short link opens the stored clip', async ({
  studio,
  browser,
  baseURL,
}) => {
  await studio.open();
  await studio.buildTimeline(['a person walks in a circle', 'a person kicks with the right leg']);
  await studio.seam(1).selectOption('F');
  const joints = await studio.generate();
  const link = await studio.share();
  const shortLink = await studio.page.getByRole('textbox', { name: 'Short link' }).inputValue();
  expect(shortLink).toMatch(/\/c\/[A-Za-z0-9_-]{21}[AQgw]$/);
  const timeline = await studio.timeline();

  await test.step('the fragment link, opened in a new context, generates the same joints within 1 mm', async () => {
    const other = await freshStudio(browser, baseURL);
    await other.open(link.slice(link.indexOf('/#')));
    const again = await other.generate(async () => {
      // The link starts the generation itself once the model is loaded.
    });
    expect(maxAbsDiff(again, joints)).toBeLessThan(1e-3);
    const opened = await other.timeline();
    expect(opened.blocks.map((b) => [b.prompt, b.durationS, b.seed])).toEqual(
      timeline.blocks.map((b) => [b.prompt, b.durationS, b.seed]),
    );
    expect(opened.modes).toEqual(['F']);
    expect(other.problems).toEqual([]);
    await other.page.context().close();
  });

  await test.step('the short link shows the stored clip (joints kept to 0.1 mm)', async () => {
    const other = await freshStudio(browser, baseURL);
    await other.open(new URL(shortLink).pathname);
    await expect.poll(() => other.nFrames()).toBe(joints.length / 66);
    expect(maxAbsDiff(await other.clipJoints(), joints)).toBeLessThanOrEqual(LIMITS.motion.precision_m);
    await expect(other.prompt(2)).toHaveValue('a person kicks with the right leg');
    await other.page.context().close();
  });

  expect(studio.problems).toEqual([]);
});

test('damaged, oversized and other-version links say so and open an empty timeline', async ({ studio }) => {
  await studio.open();
  await studio.buildTimeline(['a person bows']);
  const link = await studio.share();
  const fragment = link.slice(link.indexOf('#'));
  const flipped = fragment.slice(0, -3) + (fragment.at(-3) === 'A' ? 'B' : 'A') + fragment.slice(-2);
  const cases: [string, RegExp][] = [
    [flipped, /damaged/],
    [fragment.slice(0, -8), /damaged/],
    [`#s=1.${'A'.repeat(LIMITS.share_fragment_bytes.encoded)}`, /longer than a share link/],
    [fragment.replace('#s=1.', '#s=0.'), /another version of the studio/],
  ];
  for (const [bad, message] of cases) {
    await studio.page.goto('about:blank'); // a new page load, not a same-document fragment change
    await studio.page.goto(`/${bad}`);
    await expect(studio.studioMessage).toContainText(message);
    await expect(studio.prompt(1)).toHaveCount(0);
    // The user's own timeline is one Undo away.
    await studio.undo.click();
    await expect(studio.prompt(1)).toHaveValue('a person bows');
  }
  // A valid link made with another model: its timeline opens, with a message, and is not generated.
  const spec = {
    version: 1,
    model: 'another-model',
    blocks: [{ prompt: 'a person hops', duration_s: 3, seed: 5 }],
    modes: [],
  };
  const otherModel = `#s=1.${deflateSync(JSON.stringify(spec)).toString('base64url')}`;
  await studio.page.goto('about:blank');
  await studio.page.goto(`/${otherModel}`);
  await expect(studio.studioMessage).toContainText('made with model another-model', { timeout: 90_000 });
  await expect(studio.prompt(1)).toHaveValue('a person hops');
  expect(await studio.doneCount()).toBe(0);

  // A well-formed short link to nothing: the studio opens and says so.
  await studio.page.goto(`/c/${'A'.repeat(22)}`);
  await expect(studio.studioMessage).toContainText('points to no stored clip');
  expect(studio.problems.filter((p) => !p.includes('the server responded with a status of 404'))).toEqual([]);
});
