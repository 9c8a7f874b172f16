import { BufferGeometry, Float32BufferAttribute, LineBasicMaterial, LineSegments } from 'three';

/**
 * A grid on the floor (y = 0) of `size` metres with a line every `step` metres, each line cut into
 * `step`-long segments. Long lines (as GridHelper draws them) vanish near the camera in Chromium's
 * software GL, where a line that crosses the near plane is dropped; short segments are clipped right.
 */
export function floorGrid(
  size: number,
  step: number,
  colour: number,
): LineSegments<BufferGeometry, LineBasicMaterial> {
  const half = size / 2;
  const n = Math.round(size / step);
  const positions: number[] = [];
  for (let i = 0; i <= n; i++) {
    const across = -half + i * step;
    for (let k = 0; k < n; k++) {
      const a = -half + k * step;
      const b = a + step;
      positions.push(across, 0, a, across, 0, b); // along Z
      positions.push(a, 0, across, b, 0, across); // along X
    }
  }
  const geometry = new BufferGeometry();
  geometry.setAttribute('position', new Float32BufferAttribute(positions, 3));
  return new LineSegments(geometry, new LineBasicMaterial({ color: colour }));
}
