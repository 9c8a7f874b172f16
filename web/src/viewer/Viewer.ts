// The three.js view of one clip (a corpus take or a generated timeline): a plain class that owns the renderer, the scene, the camera, the
// orbit controls and the one clock. It reads poses straight from the joints array (T × J × 3) on each
// animation frame, so no pose data passes through React. Mounted by `ui/ViewerCanvas.tsx`.
import {
  CapsuleGeometry,
  Color,
  DirectionalLight,
  Fog,
  HemisphereLight,
  Mesh,
  MeshLambertMaterial,
  MeshStandardMaterial,
  PCFShadowMap,
  PerspectiveCamera,
  PlaneGeometry,
  Scene,
  SphereGeometry,
  SRGBColorSpace,
  Timer,
  Vector3,
  WebGLRenderer,
} from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import type { Skeleton } from '../core/skeleton';
import { Playhead } from '../timeline/playhead';
import { floorGrid } from './floorGrid';

const BACKGROUND = 0xe8ecf1;
const FLOOR = 0xd5dbe3;
const GRID = 0xa3adb9;
const GRID_STEP_M = 1;
const STAGE_SIZE_M = 40; // floor and grid, centred under the body; the fog ends before their edge
const COLOURS = { left: 0xd9822b, right: 0x2b7bb9, centre: 0x56606b, joint: 0x2f353b };
const UP = new Vector3(0, 1, 0);
// Where the camera starts, relative to the point it follows: in front of the body (which faces +Z
// at frame 0), a little to its left and above.
const CAMERA_OFFSET = new Vector3(1.9, 0.6, 3.0);
const FOLLOW_RATE = 5; // 1/s: how fast the camera catches up with the root
const FOLLOW_SNAP_M = 1.5; // a jump this far (seek, new take) moves the camera at once
const FOLLOW_DONE_M = 0.002; // close enough: stop easing (and rendering)
const MAX_STEP_S = 0.1; // a longer gap (tab in the background) is not played through

/** Limb radius in metres by the joint the bone ends at. */
function boneRadius(child: string): number {
  if (/spine|neck/.test(child)) return 0.06;
  if (/head/.test(child)) return 0.045;
  if (/collar/.test(child)) return 0.035;
  if (/hip|knee/.test(child)) return 0.055;
  if (/ankle/.test(child)) return 0.045;
  if (/foot/.test(child)) return 0.035;
  if (/shoulder|elbow/.test(child)) return 0.04;
  return 0.032; // wrists
}

function side(name: string): keyof typeof COLOURS {
  if (name.startsWith('l_')) return 'left';
  if (name.startsWith('r_')) return 'right';
  return 'centre';
}

interface Limb {
  readonly parent: number;
  readonly child: number;
  readonly restLength: number;
  readonly mesh: Mesh;
}

export class Viewer {
  readonly playhead = new Playhead();
  readonly canvas: HTMLCanvasElement;

  private readonly renderer: WebGLRenderer;
  private readonly scene = new Scene();
  private readonly camera = new PerspectiveCamera(40, 1, 0.1, 100);
  private readonly controls: OrbitControls;
  private readonly timer = new Timer();
  private readonly light = new DirectionalLight(0xffffff, 2.2);
  private readonly resizeObserver: ResizeObserver;
  private readonly joints: Mesh[] = [];
  private readonly limbs: Limb[] = [];
  private readonly disposables: { dispose(): void }[] = [];
  // Matte: Lambert looks the same here as a rough standard material, for less per-pixel work.
  // Pushed back in depth so that the grid lines on it win at any depth-buffer precision.
  private readonly floor = new Mesh(
    new PlaneGeometry(STAGE_SIZE_M, STAGE_SIZE_M),
    new MeshLambertMaterial({
      color: FLOOR,
      polygonOffset: true,
      polygonOffsetFactor: 1,
      polygonOffsetUnits: 1,
    }),
  );
  private readonly grid = floorGrid(STAGE_SIZE_M, GRID_STEP_M, GRID);

  private motion: Float32Array | Float64Array = new Float64Array(0);
  private drawnFrame = -1;
  private followHeight = 0.9;
  private dirty = true;
  private readonly tmpA = new Vector3();
  private readonly tmpB = new Vector3();
  private readonly follow = new Vector3();

  constructor(
    private readonly container: HTMLElement,
    private readonly skeleton: Skeleton,
  ) {
    this.renderer = new WebGLRenderer({ antialias: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.renderer.outputColorSpace = SRGBColorSpace;
    this.renderer.shadowMap.enabled = true;
    this.renderer.shadowMap.type = PCFShadowMap;
    this.canvas = this.renderer.domElement;
    this.canvas.setAttribute('role', 'img');
    this.canvas.setAttribute('aria-label', 'Skeleton playing the selected take');
    container.appendChild(this.canvas);

    this.scene.background = new Color(BACKGROUND);
    this.scene.fog = new Fog(BACKGROUND, 8, 19);
    this.buildStage();
    this.buildBody();

    this.camera.position.copy(CAMERA_OFFSET).add(new Vector3(0, this.followHeight, 0));
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.enableDamping = true;
    this.controls.minDistance = 1;
    this.controls.maxDistance = 15;
    this.controls.maxPolarAngle = Math.PI * 0.495; // stay above the floor
    this.controls.target.set(0, this.followHeight, 0);
    this.controls.addEventListener('change', this.markDirty);
    this.controls.update();

    this.timer.connect(document);
    this.resizeObserver = new ResizeObserver(() => this.resize());
    this.resizeObserver.observe(container);
    this.resize();
    this.renderer.setAnimationLoop(this.tick);
  }

  /** Plays `joints` (nFrames × J × 3, metres) from frame 0; the view jumps to the new root. */
  setMotion(joints: Float32Array | Float64Array, nFrames: number, fps: number): void {
    this.checkLength(joints, nFrames);
    this.motion = joints;
    this.playhead.reset(nFrames, fps);
    this.drawnFrame = -1;
    if (nFrames > 0) {
      // Keep the angle and distance the user orbited to; move both to the new take's start.
      const offset = this.tmpA.subVectors(this.camera.position, this.controls.target);
      this.followHeight = joints[1];
      this.follow.set(joints[0], this.followHeight, joints[2]);
      this.controls.target.copy(this.follow);
      this.camera.position.addVectors(this.follow, offset);
      this.controls.update();
      this.moveStage();
    }
    this.dirty = true;
  }

  /**
   * The same clip with more (or regenerated) frames: playback keeps its place and its camera, so a
   * streamed generation plays on while later segments arrive.
   */
  updateMotion(joints: Float32Array | Float64Array, nFrames: number): void {
    if (this.playhead.nFrames === 0) {
      this.setMotion(joints, nFrames, this.playhead.fps);
      return;
    }
    this.checkLength(joints, nFrames);
    this.motion = joints;
    this.playhead.extend(nFrames);
    this.drawnFrame = -1; // the frame on screen may have new data
    this.dirty = true;
  }

  /** The whole clip being shown: nFrames × J × 3 (a view; do not modify). */
  clipJoints(): Float32Array | Float64Array {
    return this.motion.subarray(0, this.playhead.nFrames * this.skeleton.nJoints * 3);
  }

  private checkLength(joints: Float32Array | Float64Array, nFrames: number): void {
    const stride = this.skeleton.nJoints * 3;
    if (joints.length < nFrames * stride) {
      throw new RangeError(`joints has ${joints.length} values, expected ${nFrames} × ${stride}`);
    }
  }

  /** The pose on screen: J × 3 numbers, a view into the motion (do not keep it across frames). */
  currentPose(): Float32Array | Float64Array {
    const stride = this.skeleton.nJoints * 3;
    const f = this.playhead.frame;
    return this.motion.subarray(f * stride, (f + 1) * stride);
  }

  dispose(): void {
    this.renderer.setAnimationLoop(null);
    this.resizeObserver.disconnect();
    this.timer.disconnect();
    this.controls.removeEventListener('change', this.markDirty);
    this.controls.dispose();
    for (const d of this.disposables) d.dispose();
    this.renderer.dispose();
    this.canvas.remove();
  }

  private readonly markDirty = (): void => {
    this.dirty = true;
  };

  private readonly tick = (timestamp: number): void => {
    this.timer.update(timestamp);
    const dt = Math.min(this.timer.getDelta(), MAX_STEP_S);
    this.playhead.advance(dt);
    const frame = this.playhead.frame;
    if (frame !== this.drawnFrame && this.playhead.nFrames > 0) {
      this.applyPose(frame * this.skeleton.nJoints * 3);
      this.drawnFrame = frame;
      this.dirty = true;
    }
    this.followRoot(dt);
    this.controls.update(); // damping; fires 'change' when the view moved
    if (this.dirty) {
      this.dirty = false;
      this.renderer.render(this.scene, this.camera);
    }
  };

  /** Eases the orbit target towards the root and carries the camera along, keeping its offset. */
  private followRoot(dt: number): void {
    if (this.playhead.nFrames === 0) return;
    const root = this.playhead.frame * this.skeleton.nJoints * 3;
    this.tmpA.set(this.motion[root], this.followHeight, this.motion[root + 2]);
    const gap = this.tmpA.distanceTo(this.follow);
    if (gap < FOLLOW_DONE_M) return;
    this.tmpB.copy(this.follow);
    if (gap > FOLLOW_SNAP_M || gap < 2 * FOLLOW_DONE_M) this.follow.copy(this.tmpA);
    else this.follow.lerp(this.tmpA, 1 - Math.exp(-FOLLOW_RATE * dt));
    this.tmpB.subVectors(this.follow, this.tmpB); // how far the target moved
    this.controls.target.add(this.tmpB);
    this.camera.position.add(this.tmpB);
    this.moveStage();
    this.dirty = true;
  }

  /**
   * The shadow covers a few metres, so the light travels with the body; so do the floor and the grid,
   * in whole grid cells (the lines stay put on screen), so that the fog always hides their edge.
   */
  private moveStage(): void {
    this.light.position.set(this.follow.x + 2.5, 6, this.follow.z + 3);
    this.light.target.position.set(this.follow.x, 0, this.follow.z);
    const x = Math.round(this.follow.x / GRID_STEP_M) * GRID_STEP_M;
    const z = Math.round(this.follow.z / GRID_STEP_M) * GRID_STEP_M;
    this.floor.position.set(x, 0, z);
    this.grid.position.set(x, 0.002, z);
  }

  /** Places the body at the pose starting at `offset` in the motion (reads it in place). */
  private applyPose(offset: number): void {
    const m = this.motion;
    this.joints.forEach((mesh, j) => {
      const o = offset + 3 * j;
      mesh.position.set(m[o], m[o + 1], m[o + 2]);
    });
    for (const limb of this.limbs) {
      const p = offset + 3 * limb.parent;
      const c = offset + 3 * limb.child;
      const a = this.tmpA.set(m[p], m[p + 1], m[p + 2]);
      const b = this.tmpB.set(m[c], m[c + 1], m[c + 2]);
      limb.mesh.position.addVectors(a, b).multiplyScalar(0.5);
      const length = b.sub(a).length();
      if (length > 1e-6) {
        limb.mesh.quaternion.setFromUnitVectors(UP, b.divideScalar(length));
        limb.mesh.scale.set(1, length / limb.restLength, 1);
      }
    }
  }

  private buildStage(): void {
    this.floor.rotation.x = -Math.PI / 2;
    this.floor.receiveShadow = true;
    this.disposables.push(this.floor.geometry, this.floor.material, this.grid.geometry, this.grid.material);

    const sky = new HemisphereLight(0xffffff, 0x8d8f91, 1.6);
    this.moveStage();
    this.light.castShadow = true;
    this.light.shadow.mapSize.set(1024, 1024);
    const shadowCamera = this.light.shadow.camera;
    shadowCamera.left = -2.5;
    shadowCamera.right = 2.5;
    shadowCamera.top = 2.5;
    shadowCamera.bottom = -2.5;
    shadowCamera.near = 1;
    shadowCamera.far = 14;
    this.light.shadow.bias = -0.0005;
    this.scene.add(this.floor, this.grid, sky, this.light, this.light.target);
  }

  private buildBody(): void {
    const { names, offsets, bones, nJoints } = this.skeleton;
    const materials = {
      left: new MeshStandardMaterial({ color: COLOURS.left, roughness: 0.6 }),
      right: new MeshStandardMaterial({ color: COLOURS.right, roughness: 0.6 }),
      centre: new MeshStandardMaterial({ color: COLOURS.centre, roughness: 0.6 }),
      joint: new MeshStandardMaterial({ color: COLOURS.joint, roughness: 0.5 }),
    };
    this.disposables.push(...Object.values(materials));

    const jointRadius = new Array<number>(nJoints).fill(0.03);
    for (const [parent, child] of bones) {
      const radius = boneRadius(names[child]);
      const [x, y, z] = offsets[child];
      // The capsule's straight part spans joint to joint at rest; poses stretch it along Y.
      const restLength = Math.max(Math.hypot(x, y, z), 0.02);
      const geometry = new CapsuleGeometry(radius, restLength, 6, 12);
      this.disposables.push(geometry);
      const mesh = new Mesh(geometry, materials[side(names[child])]);
      mesh.castShadow = true;
      this.limbs.push({ parent, child, restLength, mesh });
      this.scene.add(mesh);
      // Limb joints a little proud of the limbs; along the spine flush, for one smooth torso.
      for (const j of [parent, child]) {
        const scale = side(names[j]) === 'centre' ? 1 : 1.1;
        jointRadius[j] = Math.max(jointRadius[j], radius * scale);
      }
    }
    const head = names.indexOf('head');
    if (head >= 0) jointRadius[head] = 0.1;

    const sphere = new SphereGeometry(1, 16, 12);
    this.disposables.push(sphere);
    for (let j = 0; j < nJoints; j++) {
      // Limb joints stand out; along the spine they blend into one torso.
      const mesh = new Mesh(sphere, side(names[j]) === 'centre' ? materials.centre : materials.joint);
      mesh.scale.setScalar(jointRadius[j]);
      mesh.castShadow = true;
      this.joints.push(mesh);
      this.scene.add(mesh);
    }
  }

  private resize(): void {
    const width = Math.max(this.container.clientWidth, 1);
    const height = Math.max(this.container.clientHeight, 1);
    this.renderer.setSize(width, height);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }
}
