import { describe, expect, it } from 'vitest';
import { statusLine } from './statusLine';

describe('statusLine', () => {
  it('reads like the design example', () => {
    const line = statusLine({
      motionS: 24.6,
      wallS: 0.8412,
      backend: 'browser',
      threads: 2,
      perSegmentS: [],
    });
    expect(line).toBe('24.6 s of motion in 0.84 s (browser, 2 threads)');
  });
  it('says thread in the singular for one', () => {
    const line = statusLine({ motionS: 6, wallS: 3.456, backend: 'server', threads: 1, perSegmentS: [1] });
    expect(line).toBe('6.0 s of motion in 3.46 s (server, 1 thread)');
  });
});
