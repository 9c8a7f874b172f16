// Playwright journeys against the built studio (web/dist), in Debian's Chromium: no browser download.
import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { defineConfig } from '@playwright/test';

const PORT = 8123;
const BASE_URL = `http://127.0.0.1:${PORT}/`;
// The dance journey's own server: the committed shipped model, whose music slot is trained (the tiny
// model's is random, so no beat figure of it would mean anything).
const DANCE_PORT = 8124;
const DANCE_URL = `http://127.0.0.1:${DANCE_PORT}/`;
const root = fileURLToPath(new URL('..', import.meta.url));

if (!existsSync(`${root}web/dist/index.html`)) {
  throw new Error('web/dist/index.html is missing: run `npm run build:web` before `npm run test:e2e`');
}

// The model the server runs: AMD_MODEL_DIR if set, else the tiny random-weight model that scripts/test.sh
// makes in .cache/tiny-model (`python -m amd.tiny_model`), else the server's default (models/current.json).
function modelDir(): string | undefined {
  if (process.env['AMD_MODEL_DIR'] !== undefined) return process.env['AMD_MODEL_DIR'];
  const current = `${root}.cache/tiny-model/current.json`;
  if (!existsSync(current)) return undefined;
  const { version } = JSON.parse(readFileSync(current, 'utf8')) as { version: string };
  return `${root}.cache/tiny-model/${version}`;
}
const model = modelDir();

/** models/<models/current.json's version>: the model the studio ships. */
function shippedModelDir(): string {
  const { version } = JSON.parse(readFileSync(`${root}models/current.json`, 'utf8')) as { version: string };
  return `${root}models/${version}`;
}

// The studio is served as in production: `amd serve` (FastAPI, web/dist behind COOP/COEP and the CSP).
const server = {
  name: 'amd serve',
  command: `cd .. && .venv/bin/amd serve --port ${PORT}`,
  env: {
    ...(process.env as Record<string, string>),
    ...(model !== undefined ? { AMD_MODEL_DIR: model } : {}),
  },
};

export default defineConfig({
  testDir: 'tests',
  outputDir: 'test-results',
  fullyParallel: false,
  workers: 1,
  retries: 0,
  forbidOnly: process.env['CI'] !== undefined,
  timeout: 60_000,
  expect: { timeout: 10_000 },
  reporter: [['list']],
  use: {
    baseURL: BASE_URL,
    headless: true,
    viewport: { width: 1280, height: 720 },
    trace: 'retain-on-failure',
    screenshot: 'only-on-failure',
    launchOptions: {
      executablePath: '/usr/bin/chromium',
      args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage'],
    },
  },
  projects: [
    { name: 'studio', testIgnore: /dance\.spec\.ts$/ },
    { name: 'dance', testMatch: /dance\.spec\.ts$/, use: { baseURL: DANCE_URL } },
  ],
  webServer: [
    {
      ...server,
      url: BASE_URL,
      reuseExistingServer: false,
      // The server loads the model (ONNX sessions, the text encoder) before it answers: on a busy 2-core
      // machine that alone has taken over a minute.
      timeout: 180_000,
      stdout: 'pipe',
      stderr: 'pipe',
    },
    {
      name: 'amd serve (shipped model)',
      command: `cd .. && .venv/bin/amd serve --port ${DANCE_PORT}`,
      env: { ...(process.env as Record<string, string>), AMD_MODEL_DIR: shippedModelDir() },
      url: DANCE_URL,
      reuseExistingServer: false,
      timeout: 180_000,
      stdout: 'pipe',
      stderr: 'pipe',
    },
  ],
});
