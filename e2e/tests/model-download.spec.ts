import { expect, test } from '../fixtures';

test.setTimeout(180_000);

// A failed download is a console error of the browser's own ("Failed to load resource"), expected here.
const isDownloadNote = (p: string): boolean => p.includes('Failed to load resource');

test('a model file that 404s shows a retry, not a crash, and Retry loads the model', async ({
  studio,
  page,
}) => {
  await page
    .context()
    .route('**/models/*/denoiser.onnx', (route) => route.fulfill({ status: 404, body: 'gone' }));
  await studio.open();
  await expect(studio.modelError).toContainText('Could not load the model', { timeout: 90_000 });
  await expect(studio.generateButton).toBeDisabled();
  // The timeline still works without a model.
  await studio.addPrompt.click();
  await studio.prompt(1).fill('a person stretches');
  await page.context().unrouteAll();
  await studio.modelError.getByRole('button', { name: 'Retry' }).click();
  await studio.waitForModel();
  await expect(studio.modelError).toHaveCount(0);
  expect(studio.problems.filter((p) => !isDownloadNote(p))).toEqual([]);
});

test('a model file with one flipped byte fails its integrity check, shows a retry, and Retry loads it', async ({
  studio,
  page,
}) => {
  await page.context().route('**/models/*/denoiser.onnx', async (route) => {
    const response = await route.fetch();
    const body = Buffer.from(await response.body());
    body[body.length >> 1] ^= 0x01;
    await route.fulfill({ response, body });
  });
  await studio.open();
  await expect(studio.modelError).toContainText('Could not load the model', { timeout: 90_000 });
  await expect(studio.modelError).toContainText(/sha384|integrity|match/i);
  await page.context().unrouteAll();
  await studio.modelError.getByRole('button', { name: 'Retry' }).click();
  await studio.waitForModel();
  expect(studio.problems.filter((p) => !isDownloadNote(p))).toEqual([]);
});
