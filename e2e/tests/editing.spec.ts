import { expect, LIMITS, test } from '../fixtures';

test('editing: bad input is named next to its cause, reorder by keys, duplicate, delete, undo and redo', async ({
  studio,
  page,
}) => {
  await studio.open();

  await test.step('an empty or over-long prompt blocks Generate with the message beside it', async () => {
    await studio.addPrompt.click();
    await studio.addPrompt.click();
    await studio.prompt(2).fill('a person waves');
    await expect(studio.block(1).getByRole('alert')).toHaveText(/^Write a prompt/);
    await expect(studio.prompt(1)).toHaveAttribute('aria-invalid', 'true');
    await expect(studio.generateButton).toBeDisabled();
    await studio.prompt(1).fill('x'.repeat(LIMITS.prompt.max_code_points + 1));
    await expect(studio.block(1).getByRole('alert')).toHaveText(/at most \d+ characters/);
    await studio.prompt(1).fill('a person walks');
    await expect(studio.block(1).getByRole('alert')).toHaveCount(0);
  });

  await test.step('Alt+↓ moves a block, Duplicate copies it, Delete removes it, Undo/Redo step back and forth', async () => {
    await studio.prompt(1).press('Alt+ArrowDown');
    await expect(studio.prompt(1)).toHaveValue('a person waves');
    await expect(studio.prompt(2)).toHaveValue('a person walks');
    await page.getByRole('button', { name: 'Duplicate block 2' }).click();
    await expect(studio.prompt(3)).toHaveValue('a person walks');
    const t = await studio.timeline();
    expect(t.blocks[2].seed).toBe(t.blocks[1].seed);
    await page.getByRole('button', { name: 'Delete block 1' }).click();
    await expect(studio.prompt(1)).toHaveValue('a person walks');
    await expect(studio.prompt(3)).toHaveCount(0);
    await studio.undo.click();
    await expect(studio.prompt(1)).toHaveValue('a person waves');
    await studio.blur();
    await page.keyboard.press('Control+Shift+Z');
    await expect(studio.prompt(1)).toHaveValue('a person walks');
  });

  await test.step('the block limit stops Add prompt', async () => {
    for (let n = (await studio.timeline()).blocks.length; n < LIMITS.blocks.max; n++) {
      await studio.addPrompt.click();
    }
    await expect(studio.addPrompt).toBeDisabled();
  });

  await test.step('the timeline fits a phone screen', async () => {
    await page.setViewportSize({ width: 390, height: 844 });
    for (const control of [
      studio.prompt(1),
      studio.generateButton,
      page.getByRole('button', { name: 'Delete block 1', exact: true }),
    ]) {
      const box = await control.boundingBox();
      expect(box?.x ?? -1).toBeGreaterThanOrEqual(0);
      expect((box?.x ?? 0) + (box?.width ?? 1000)).toBeLessThanOrEqual(390);
    }
    expect(await page.evaluate(() => document.documentElement.scrollWidth)).toBeLessThanOrEqual(390);
    await page.setViewportSize({ width: 1280, height: 720 });
  });

  await test.step('a corrupt saved timeline gives an empty one and a message, not a crash', async () => {
    await page.evaluate(() => localStorage.setItem('amd-studio.timeline', '{"version":1,"blocks":[{"id":'));
    await page.reload();
    await studio.open();
    await expect(studio.studioMessage).toContainText('could not be read');
    await expect(studio.prompt(1)).toHaveCount(0);
    await expect(studio.addPrompt).toBeEnabled();
  });

  expect(studio.problems).toEqual([]);
});
