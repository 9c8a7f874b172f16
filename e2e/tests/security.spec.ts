// S2 (RELIABILITY.md §4 and §5): the studio, served by `amd serve`, loads and generates in a real browser
// under its Content-Security-Policy with zero violations and zero console errors, is cross-origin isolated,
// and every response it fetched (page, scripts, worker, onnxruntime's .wasm, model files, API) carries the
// headers of §4. A positive control proves the violation listener is not deaf.
import type { Response } from '@playwright/test';
import { expect, test } from '../fixtures';

// RELIABILITY.md §4, written out as directive -> sources: the journey compares sets, so the order of
// directives or sources in the header does not matter, but each source does.
const EXPECTED_CSP: Record<string, string[]> = {
  'default-src': ["'self'"],
  'script-src': ["'self'", "'wasm-unsafe-eval'"],
  'worker-src': ["'self'"],
  'img-src': ["'self'", 'data:', 'blob:'],
  'connect-src': ["'self'"],
  'object-src': ["'none'"],
  'base-uri': ["'none'"],
  'frame-ancestors': ["'none'"],
};

const EXPECTED_HEADERS: Record<string, string> = {
  'cross-origin-opener-policy': 'same-origin',
  'cross-origin-embedder-policy': 'require-corp',
  'cross-origin-resource-policy': 'same-origin',
  'x-content-type-options': 'nosniff',
  'referrer-policy': 'no-referrer',
};

function parseCsp(header: string): Record<string, string[]> {
  const out: Record<string, string[]> = {};
  for (const directive of header.split(';')) {
    const [name, ...sources] = directive.trim().split(/\s+/);
    if (name) out[name.toLowerCase()] = sources.sort();
  }
  return out;
}

const sorted = (csp: Record<string, string[]>): Record<string, string[]> =>
  Object.fromEntries(Object.entries(csp).map(([k, v]) => [k, [...v].sort()]));

interface Seen {
  url: string;
  status: number;
  headers: Record<string, string>;
}

test('S2 the studio generates under its CSP with 0 violations, isolated, every response with the §4 headers', async ({
  studio,
  page,
  baseURL,
}) => {
  test.setTimeout(180_000);
  const origin = new URL(baseURL ?? '/').origin;
  // Responses of the whole context: the generation worker's fetches (.wasm, model files) included.
  const pending: Promise<Seen>[] = [];
  page.context().on('response', (r: Response) => {
    if (new URL(r.url()).origin !== origin) return;
    pending.push(r.allHeaders().then((headers) => ({ url: r.url(), status: r.status(), headers })));
  });

  await test.step('loads cross-origin isolated and generates one block in the browser', async () => {
    await studio.open();
    expect(await page.evaluate(() => crossOriginIsolated)).toBe(true);
    await studio.buildTimeline(['a person walks forward']);
    const joints = await studio.generate();
    expect(joints.length).toBeGreaterThan(0);
    await expect(studio.statusLine).toHaveText(/\(browser, \d+ threads?\)/);
  });

  // 0 CSP violations, 0 console errors, after loading and generating.
  expect(studio.cspViolations).toEqual([]);
  expect(studio.problems).toEqual([]);

  await test.step('every same-origin response carries the §4 headers and exactly the §4 CSP', async () => {
    const seen = await Promise.all(pending);
    const paths = seen.map((s) => new URL(s.url).pathname);
    // What the journey must have fetched for the check to mean something.
    expect(paths).toContain('/');
    expect(paths.some((p) => /^\/assets\/.+\.js$/.test(p))).toBe(true);
    expect(paths.some((p) => /^\/assets\/worker-.+\.js$/.test(p))).toBe(true);
    expect(paths.some((p) => p.endsWith('.wasm'))).toBe(true);
    expect(paths.some((p) => /^\/models\/[^/]+\/denoiser\.onnx$/.test(p))).toBe(true);
    expect(paths.some((p) => p.startsWith('/api/'))).toBe(true);
    for (const s of seen) {
      for (const [name, value] of Object.entries(EXPECTED_HEADERS)) {
        expect(s.headers[name], `${name} on ${s.url}`).toBe(value);
      }
      const csp = s.headers['content-security-policy'] ?? '';
      expect(parseCsp(csp), `CSP on ${s.url}`).toEqual(sorted(EXPECTED_CSP));
      expect(csp).not.toMatch(/'unsafe-inline'|'unsafe-eval'|(^|\s)\*(\s|;|$)/);
      expect(Object.keys(s.headers).filter((h) => h.startsWith('access-control-allow-'))).toEqual([]);
      if (new URL(s.url).pathname.endsWith('.wasm')) {
        expect(s.headers['content-type'], s.url).toBe('application/wasm');
      }
    }
    console.log(`S2: ${seen.length} same-origin responses checked (${new Set(paths).size} paths)`);
  });

  await test.step('positive control: an inline script is blocked and reported as a violation', async () => {
    await page.evaluate(() => {
      const script = document.createElement('script');
      script.textContent = 'window.__amdInlineRan = true;';
      document.body.append(script);
    });
    await expect.poll(() => studio.cspViolations.length).toBeGreaterThan(0);
    expect(studio.cspViolations[0]).toMatch(/^script-src/);
    expect(await page.evaluate(() => '__amdInlineRan' in window)).toBe(false);
  });
});
