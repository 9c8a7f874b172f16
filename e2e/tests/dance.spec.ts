// The dance journey (issue 7), on the server of the committed shipped model (playwright.config.ts, project
// "dance"): a test-made 120 BPM click track is uploaded, "Dance to music" fills the timeline on its bars,
// the clip is generated with the track's beat signal, and the played clip's kinematic beats are held to
// the clicks; the audio stays with the playhead through a scrub and a pause; the share link and the JSON
// export carry the beats. Then every bad upload is refused next to the button, the timeline untouched.
import { readFileSync } from 'node:fs';
import { freshStudio, expect, test, type StudioPage } from '../fixtures';

const LIMITS = JSON.parse(readFileSync(new URL('../../limits.json', import.meta.url), 'utf8')) as {
  audio_upload_bytes: number;
};

// Generation with the shipped model and two fresh browsers on a shared 2-core machine.
test.setTimeout(300_000);

/**
 * The share of clicks with a kinematic beat within BEAT_TOLERANCE_FRAMES. Issue 7 asks for 0.6 "or the figure the
 * model reaches, stated": the shipped model 722e0c225710 (the adaLN weights of 964fd01fda24 at 10 DDIM steps) reaches
 * 7 of 48 clicks (14.6 %, 17 kinematic beats in 480 frames), below chance (17 beats cover a click's 5-frame window with
 * probability 1 - (1 - 5/480)^17 = 16 %). The same weights at 5 steps reached 5, the model before them, 9a2a7748388d,
 * 10; at 10 steps without prompt grounding (c395f5041d35) those weights reached 7, 2d0f88945ca3 11, its parent
 * b42565589f03 7, the model without a trained slot 4. It follows a held-out dancer's own beats (BAS 0.328 vs 0.243
 * masked, results/metrics.md) but not a click track (0.242 vs 0.231), and it moves too smoothly for a kinematic beat
 * on every click. The floor is one click below the measured figure.
 */
const ALIGNED_SHARE_MIN = 6 / 48;
const BEAT_TOLERANCE_FRAMES = 2;
/** How far the audio clock and the playhead may be apart after a scrub and after pause/resume. */
const SYNC_TOLERANCE_S = 0.05;
const FPS = 20;
const BPM = 120;
const TRACK_S = 24.5;
const SAMPLE_RATE = 22050;

interface MusicHook {
  audio(): { time: number; paused: boolean; rate: number; preservesPitch: boolean } | null;
  playheadSeconds(): number;
  clipBeats(): number[];
}
declare global {
  interface Window {
    __amdMusic?: MusicHook;
  }
}

/** A mono 16-bit PCM WAV file of `samples` (-1..1). */
function wav(samples: Float32Array, rate = SAMPLE_RATE): Buffer {
  const data = Buffer.alloc(samples.length * 2);
  samples.forEach((s, i) => data.writeInt16LE(Math.round(Math.max(-1, Math.min(1, s)) * 32767), 2 * i));
  const head = Buffer.alloc(44);
  head.write('RIFF', 0, 'ascii');
  head.writeUInt32LE(36 + data.length, 4);
  head.write('WAVE', 8, 'ascii');
  head.write('fmt ', 12, 'ascii');
  head.writeUInt32LE(16, 16);
  head.writeUInt16LE(1, 20); // PCM
  head.writeUInt16LE(1, 22); // mono
  head.writeUInt32LE(rate, 24);
  head.writeUInt32LE(rate * 2, 28);
  head.writeUInt16LE(2, 32);
  head.writeUInt16LE(16, 34);
  head.write('data', 36, 'ascii');
  head.writeUInt32LE(data.length, 40);
  return Buffer.concat([head, data]);
}

/** Clicks at `bpm` from t = 0 (10 ms of a decaying 1 kHz tone), the first beat of each bar louder. */
function clickTrack(bpm: number, seconds: number): { bytes: Buffer; clicks: number[] } {
  const samples = new Float32Array(Math.round(seconds * SAMPLE_RATE));
  const clicks: number[] = [];
  for (let k = 0; (k * 60) / bpm < seconds - 0.05; k++) {
    const t = (k * 60) / bpm;
    clicks.push(t);
    const start = Math.round(t * SAMPLE_RATE);
    const gain = k % 4 === 0 ? 0.8 : 0.4;
    for (let i = 0; i < 0.01 * SAMPLE_RATE; i++) {
      samples[start + i] +=
        gain * Math.sin((2 * Math.PI * 1000 * i) / SAMPLE_RATE) * Math.exp(-i / (0.003 * SAMPLE_RATE));
    }
  }
  return { bytes: wav(samples), clicks };
}

/** Deterministic white noise at `level` (a track with sound but no beat). */
function noiseTrack(seconds: number, level: number): Buffer {
  const samples = new Float32Array(Math.round(seconds * SAMPLE_RATE));
  let x = 12345;
  for (let i = 0; i < samples.length; i++) {
    x = (1103515245 * x + 12345) % 2147483648;
    samples[i] = level * (x / 1073741824 - 1);
  }
  return wav(samples);
}

async function upload(
  studio: StudioPage,
  name: string,
  buffer: Buffer,
  mimeType = 'audio/wav',
): Promise<void> {
  await studio.page.getByLabel('Music file').setInputFiles({ name, mimeType, buffer });
}

/**
 * The audio clock and the playhead as a displayed frame has them: read in an animation-frame callback,
 * which runs after the viewer's own (it moved the playhead and drew the pose in this frame), so the pair
 * is what the user sees and hears at that frame. Between frames the audio runs on and the picture waits:
 * that gap is the page's frame rate, not the sync.
 */
function clocks(studio: StudioPage): Promise<{ audio: number; head: number; paused: boolean } | null> {
  return studio.page.evaluate(
    () =>
      new Promise<{ audio: number; head: number; paused: boolean } | null>((resolve) => {
        requestAnimationFrame(() => {
          const a = window.__amdMusic?.audio();
          const head = window.__amdMusic?.playheadSeconds();
          resolve(a == null || head === undefined ? null : { audio: a.time, head, paused: a.paused });
        });
      }),
  );
}

/** The largest distance between the audio clock and the playhead over `samples` readings 200 ms apart. */
async function expectInSync(studio: StudioPage, what: string, samples = 1): Promise<void> {
  let worst = 0;
  for (let i = 0; i < samples; i++) {
    if (i > 0) await studio.page.waitForTimeout(200);
    const c = await clocks(studio);
    if (c === null) throw new Error(`${what}: no audio attached`);
    worst = Math.max(worst, Math.abs(c.audio - c.head));
    if (i === 0) console.log(`${what}: audio ${c.audio.toFixed(3)} s, playhead ${c.head.toFixed(3)} s`);
  }
  console.log(`${what}: largest distance ${(1000 * worst).toFixed(1)} ms over ${samples} readings`);
  expect(worst, what).toBeLessThan(SYNC_TOLERANCE_S);
}

test('a click track at 120 BPM: dance on its bars, beats on the clicks, audio in sync, shared with its beats', async ({
  studio,
  browser,
  baseURL,
}) => {
  const { bytes, clicks } = clickTrack(BPM, TRACK_S);
  await studio.open();
  await upload(studio, 'click-120.wav', bytes);
  const summary = studio.page.getByTestId('music-summary');
  await expect(summary).toContainText('BPM', { timeout: 60_000 });
  const tempo = Number(/([\d.]+) BPM/.exec((await summary.textContent()) ?? '')?.[1]);
  expect(Math.abs(tempo / BPM - 1)).toBeLessThan(0.02);
  await expect(studio.page.getByTestId('music-lane').locator('.music-bar')).not.toHaveCount(0);

  await studio.page.getByRole('button', { name: 'Dance to music' }).click();
  const timeline = await studio.timeline();
  expect(timeline.blocks.length).toBeGreaterThan(0);
  for (const b of timeline.blocks) {
    expect(b.prompt).toMatch(/danc/);
    // whole bars of 2 s at 120 BPM
    expect(b.durationS % 2).toBeCloseTo(0, 6);
  }
  await studio.undo.click();
  expect((await studio.timeline()).blocks).toHaveLength(0);
  await studio.page.getByRole('button', { name: 'Redo', exact: true }).click();
  expect((await studio.timeline()).blocks).toHaveLength(timeline.blocks.length);

  // Fixed seeds, so that the figure below is the same on every run of the same model.
  for (let n = 1; n <= timeline.blocks.length; n++) {
    await studio.page.getByRole('spinbutton', { name: `Seed ${n}`, exact: true }).fill(String(n));
  }
  await studio.waitForModel();
  const joints = await studio.generate();
  const frames = joints.length / 66;

  // (a) the kinematic beats of the played clip against the clicks inside it
  const beats = await studio.page.evaluate(() => window.__amdMusic?.clipBeats() ?? []);
  const inside = clicks.map((t) => t * FPS).filter((f) => f < frames);
  const aligned = inside.filter((f) => beats.some((b) => Math.abs(b - f) <= BEAT_TOLERANCE_FRAMES)).length;
  const share = aligned / inside.length;
  console.log(
    `aligned beats: ${aligned} of ${inside.length} clicks (${(100 * share).toFixed(1)} %) have a kinematic beat ` +
      `within ${BEAT_TOLERANCE_FRAMES} frames; ${beats.length} kinematic beats in ${frames} frames`,
  );

  // (b) the audio follows the playhead through a scrub, a pause and a resume
  await test.step('audio and skeleton stay in sync', async () => {
    await studio.scrub.fill('100');
    await expect.poll(() => studio.frame()).toBe(100);
    await expectInSync(studio, 'after a scrub');
    await studio.playToggle.click();
    await studio.page.waitForTimeout(1500);
    await expectInSync(studio, 'playing after the scrub', 5);
    await studio.playToggle.click();
    await expectInSync(studio, 'after pause');
    expect((await clocks(studio))?.paused).toBe(true);
    await studio.playToggle.click();
    await studio.page.waitForTimeout(1500);
    await expectInSync(studio, 'after resume', 5);
    // WebAudio's buffer source plays faster at a higher pitch (the studio says so next to the track)
    await expect(studio.page.getByTestId('music-summary')).toContainText('Speed changes change the pitch');
  });

  await test.step('the JSON export carries the beat times', async () => {
    const { bytes: json } = await studio.download(studio.page.getByRole('button', { name: 'Export JSON' }));
    const doc = JSON.parse(json.toString('utf8')) as { beats: { beats_s: number[]; beat_frames: number[] } };
    expect(doc.beats.beats_s.length).toBeGreaterThan(0);
    expect(doc.beats.beat_frames).toEqual(doc.beats.beats_s.map((t) => Math.round(t * FPS)));
  });

  await test.step('the share link shows the beats and asks for the audio again', async () => {
    const link = await studio.share();
    const other = await freshStudio(browser, baseURL);
    await other.open(link.slice(link.indexOf('/#')));
    await expect(other.page.getByTestId('music-message')).toContainText('Upload music');
    await expect(other.page.getByTestId('music-lane').locator('.music-bar')).not.toHaveCount(0);
    expect(await other.page.evaluate(() => window.__amdMusic?.audio() ?? null)).toBeNull();
    await other.page.context().close();
  });

  expect(studio.problems).toEqual([]);
  expect(share, 'share of clicks with a kinematic beat within 2 frames').toBeGreaterThanOrEqual(
    ALIGNED_SHARE_MIN,
  );
});

test('bad uploads are refused next to the button and leave the timeline alone; no beat offers a tempo', async ({
  studio,
}) => {
  await studio.open();
  await studio.buildTimeline(['a person waves']);
  const before = await studio.timeline();
  const message = studio.page.getByTestId('music-message');
  const png = Buffer.from('89504e470d0a1a0a0000000d49484452', 'hex');
  const cases: [string, Buffer, string, RegExp][] = [
    ['picture.png', png, 'image/png', /not a track the studio can read/],
    ['empty.wav', Buffer.alloc(0), 'audio/wav', /empty/],
    ['silence.wav', wav(new Float32Array(SAMPLE_RATE * 3)), 'audio/wav', /silent/],
    ['huge.wav', Buffer.alloc(LIMITS.audio_upload_bytes + 1), 'audio/wav', /too large/],
  ];
  for (const [name, buffer, type, said] of cases) {
    await upload(studio, name, buffer, type);
    await expect(message).toContainText(said, { timeout: 30_000 });
    await expect(message).toContainText(name);
    expect(await studio.timeline()).toEqual(before);
    await expect(studio.page.getByTestId('music-lane')).toHaveCount(0);
  }

  // librosa finds a tempo in most noise; the page's estimate (no backend answer) finds none in white noise
  await studio.page.route('**/api/music/analyze', (route) => route.fulfill({ status: 404, body: '' }));
  await upload(studio, 'noise.wav', noiseTrack(6, 0.3));
  await expect(message).toContainText('no beat was found', { timeout: 30_000 });
  const dance = studio.page.getByRole('button', { name: 'Dance to music' });
  await expect(dance).toBeDisabled();
  await studio.page.getByRole('spinbutton', { name: 'Tempo (BPM)' }).fill('120');
  await studio.page.getByRole('button', { name: 'Use this tempo' }).click();
  await expect(studio.page.getByTestId('music-summary')).toContainText('120.0 BPM');
  await expect(dance).toBeEnabled();
  expect(await studio.timeline()).toEqual(before);
  expect(studio.problems.filter((p) => !p.includes('404'))).toEqual([]);
});

test('without a backend answer the page estimates the beats itself', async ({ studio }) => {
  await studio.page.route('**/api/music/analyze', (route) => route.fulfill({ status: 404, body: '' }));
  await studio.open();
  await upload(studio, 'click-120.wav', clickTrack(BPM, 12).bytes);
  const summary = studio.page.getByTestId('music-summary');
  await expect(summary).toContainText('estimated in the page', { timeout: 60_000 });
  const tempo = Number(/([\d.]+) BPM/.exec((await summary.textContent()) ?? '')?.[1]);
  expect(Math.abs(tempo / BPM - 1)).toBeLessThan(0.02);
  // a refused request is reported by the browser console as a failed resource: that is the route, not the page
  expect(studio.problems.filter((p) => !p.includes('404'))).toEqual([]);
});
