import { expect, test } from '../fixtures';

// Far from every caption of any model trained on our corpus (no swimming in it): "unknown" for the shipped
// model and for the tiny one the e2e server runs.
const OUTSIDE = 'a person swims across the lake';

// A model load and a few encoder runs on a shared 2-core machine.
test.setTimeout(180_000);

test('what the model knows: unknown prompts get a suggestion that fixes them, the card, ready timelines', async ({
  studio,
  page,
}) => {
  await studio.open();
  await studio.waitForModel();

  await test.step('an empty timeline offers ready timelines; one click fills it, one undo empties it', async () => {
    const ready = page.getByRole('region', { name: 'Ready timelines' });
    await expect(ready).toBeVisible();
    const first = ready.getByRole('listitem').first();
    const prompts = ((await first.locator('.note').textContent()) ?? '').trim().split(' → ');
    expect(prompts.length).toBeGreaterThanOrEqual(2);
    await first.getByRole('button').click();
    expect((await studio.timeline()).blocks.map((b) => b.prompt)).toEqual(prompts);
    for (let n = 1; n <= prompts.length; n++) {
      await expect(studio.prompt(n)).toHaveValue(prompts[n - 1]);
      // Captions of the model's own bank: known.
      await expect(studio.block(n).getByTestId('badge')).toHaveText('known');
    }
    await expect(ready).toHaveCount(0);
    await studio.undo.click();
    await expect(studio.prompt(1)).toHaveCount(0);
    await expect(page.getByRole('region', { name: 'Ready timelines' })).toBeVisible();
  });

  await test.step('an outside-the-corpus prompt is unknown, says what the model will do instead', async () => {
    await studio.addPrompt.click();
    await studio.prompt(1).fill(OUTSIDE);
    const block = studio.block(1);
    await expect(block.getByTestId('badge')).toHaveText('unknown');
    await expect(block.getByTestId('closest')).toContainText(
      /^closest: .+ the model will probably do that instead/,
    );
    // Generation of an unknown prompt stays allowed.
    await expect(studio.generateButton).toBeEnabled();
  });

  await test.step('the page understands the prompt as POST /api/generate does (same badge, closest, content, style)', async () => {
    const { version } = (await (await page.request.get('/api/models')).json()) as { version: string };
    const spec = {
      version: 1,
      model: version,
      blocks: [{ prompt: OUTSIDE, duration_s: 2, seed: 1 }],
      modes: [],
    };
    const answer = await page.request.post('/api/generate', { data: spec });
    expect(answer.status()).toBe(200);
    const { segments } = (await answer.json()) as {
      segments: {
        understanding: { badge: string; content: string; style: string; nearest: { caption: string }[] };
      }[];
    };
    const u = segments[0].understanding;
    const block = studio.block(1);
    await expect(block.getByTestId('badge')).toHaveText(u.badge);
    await expect(block.getByTestId('closest')).toContainText(`closest: ${u.nearest[0].caption} `);
    await expect(block.getByText(`likely ${u.content.replaceAll('-', ' ')}, ${u.style}`)).toBeVisible();
    const shown = await block
      .getByRole('group', { name: 'Suggestions for prompt 1' })
      .getByRole('button')
      .allTextContents();
    expect(shown).toEqual(u.nearest.map((n) => n.caption).filter((c) => c !== OUTSIDE));
  });

  await test.step('clicking a suggestion replaces the prompt and the badge becomes known; undo brings it back', async () => {
    const block = studio.block(1);
    const suggestion = block
      .getByRole('group', { name: 'Suggestions for prompt 1' })
      .getByRole('button')
      .first();
    const caption = (await suggestion.textContent()) ?? '';
    expect(caption.length).toBeGreaterThan(0);
    await expect(block.getByTestId('closest')).toContainText(caption);
    await suggestion.click();
    await expect(studio.prompt(1)).toHaveValue(caption);
    await expect(block.getByTestId('badge')).toHaveText('known');
    await expect(block.getByTestId('closest')).toHaveCount(0);
    await studio.undo.click();
    await expect(studio.prompt(1)).toHaveValue(OUTSIDE);
    await expect(block.getByTestId('badge')).toHaveText('unknown');
  });

  await test.step('an empty or control-character prompt gets the validator message, no badge', async () => {
    const block = studio.block(1);
    await studio.prompt(1).fill('   ');
    await expect(block.getByRole('alert')).toHaveText(/^Write a prompt/);
    await expect(block.getByTestId('badge')).toHaveCount(0);
    await studio.prompt(1).fill('walks\u0007');
    await expect(block.getByRole('alert')).toHaveText(/control character/);
    await expect(block.getByTestId('badge')).toHaveCount(0);
  });

  await test.step('"What this model knows" lists every content of the manifest', async () => {
    const models = (await (await page.request.get('/api/models')).json()) as {
      manifest: { vocabulary: { contents: Record<string, { takes: number }>; dance_styles: string[] } };
    };
    const contents = Object.keys(models.manifest.vocabulary.contents);
    expect(contents.length).toBeGreaterThan(0);
    await page.getByRole('button', { name: 'What this model knows' }).click();
    const card = page.getByRole('region', { name: 'What this model knows' });
    await expect(card.getByRole('heading', { name: 'What this model knows' })).toBeVisible();
    const table = card.getByRole('table', { name: 'Contents' });
    const rows = table.getByRole('rowheader');
    await expect(rows).toHaveText(contents);
    for (const name of contents) {
      const row = table.getByRole('row').filter({ has: page.getByRole('rowheader', { name, exact: true }) });
      await expect(row.getByRole('cell').first()).toHaveText(
        String(models.manifest.vocabulary.contents[name].takes),
      );
    }
  });

  expect(studio.problems).toEqual([]);
});
