/**
 * The 3D viewer (three.js, WebGL). It reads the app state and the playhead and
 * draws them; it owns no app state (only its camera). Skeletons are instanced
 * cylinders and spheres, allocated once per skeleton size and updated in place.
 *
 * Colours: the observation's left/right limbs red/black (the paper's); each
 * sample its own colour of a qualitative palette (web/palette.ts), its left
 * side lighter and its right side darker. With a sample highlighted, it is
 * drawn thicker and the others thin and translucent.
 *
 * Drawing is on demand: `update` (called every animation frame) draws only when
 * what it shows changed (the state it reads, the playhead's frame, the camera,
 * the size). While the worker samples, playback is not drawn, so a software
 * rasteriser (SwiftShader) leaves the CPU to the network; while a video is
 * recorded every frame is drawn.
 */
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import type { Manifest } from '../src/manifest';
import { sampleColor, sideShade } from './palette';
import { type Side, jointSide, rotateSubtree } from './skeleton';
import { type AppState, playhead, type TeachData, type Track } from './state';
import { BRANCHES, teachPoses } from './teach';
import { recording } from './video';

const PALETTE = {
  obs: { left: 0xd62839, right: 0x202026, centre: 0x7a3a42 },
  /** History frames that came from a continued sample. */
  continued: { left: 0x6f8fa3, right: 0x33495a, centre: 0x4d6676 },
  gt: 0x7d8590,
  target: 0xf08c1a,
  editor: { left: 0xd62839, right: 0x202026, centre: 0x7a3a42 },
  active: 0xf08c1a,
  background: 0xf3f4f6,
};

export type CameraPreset = 'front' | 'side' | 'top' | 'reset';
const PRESET_KEYS: Record<string, CameraPreset> = { f: 'front', s: 'side', t: 'top', r: 'reset' };
/** The default viewing direction (from the target to the camera). */
const DEFAULT_DIR = new THREE.Vector3(2.6, -4.2, 1.9 - 0.85).normalize();

const MAX_SAMPLES = 50;
const R = 0.022;
const Y_AXIS = new THREE.Vector3(0, 1, 0);
const Z_AXIS = new THREE.Vector3(0, 0, 1);
const _a = new THREE.Vector3();
const _b = new THREE.Vector3();
const _d = new THREE.Vector3();
const _q = new THREE.Quaternion();
const _s = new THREE.Vector3();
const _m = new THREE.Matrix4();
const _c = new THREE.Color();
const _bg = new THREE.Color(PALETTE.background);
const ACTIVE = new THREE.Color(PALETTE.active);

type Rect = { x: number; y: number; w: number; h: number };
interface Cell {
  x: number;
  y: number;
}
/** One skeleton as drawn: which thing it is, its pose (track coordinates) and its cell. */
interface Drawn {
  /** Sample index, -1 the history, -2 not pickable (ground truth, target, teaching branches). */
  id: number;
  kind: 'sample' | 'history' | 'gt' | 'target' | 'editor' | 'teach';
  pose: ArrayLike<number>;
  off: number;
  dx: number;
  dy: number;
  /** The grid cell it is drawn in (CSS pixels of the canvas), if any. */
  cell: number;
}

/** Many skeletons of one joint layout as two instanced meshes. */
class SkeletonBatch {
  readonly bones: THREE.InstancedMesh;
  readonly joints: THREE.InstancedMesh;
  private nb = 0;
  private nj = 0;

  constructor(readonly capacity: number, readonly parents: number[], material: THREE.Material, jointScale = 1.5) {
    const J = parents.length;
    const boneGeo = new THREE.CylinderGeometry(1, 1, 1, 10, 1, false);
    const jointGeo = new THREE.SphereGeometry(jointScale, 14, 10);
    this.bones = new THREE.InstancedMesh(boneGeo, material, capacity * (J - 1));
    this.joints = new THREE.InstancedMesh(jointGeo, material, capacity * J);
    for (const m of [this.bones, this.joints]) {
      m.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
      m.setColorAt(0, _c.set(0xffffff)); // allocates instanceColor
      m.instanceColor!.setUsage(THREE.DynamicDrawUsage);
      m.frustumCulled = false;
      m.count = 0;
    }
  }

  begin(): void {
    this.nb = 0;
    this.nj = 0;
  }

  /** One skeleton: pose [J][3] at `off`, shifted by (dx, dy), coloured per joint. */
  add(pose: ArrayLike<number>, off: number, colors: THREE.Color[], radius: number, dx = 0, dy = 0): void {
    const J = this.parents.length;
    if (this.nj + J > this.capacity * J) return;
    for (let j = 0; j < J; j++) {
      const o = off + j * 3;
      _a.set(pose[o] + dx, pose[o + 1] + dy, pose[o + 2]);
      _m.makeScale(radius, radius, radius).setPosition(_a);
      this.joints.setMatrixAt(this.nj, _m);
      this.joints.setColorAt(this.nj, colors[j]);
      this.nj++;
      const p = this.parents[j];
      if (p < 0) continue;
      const po = off + p * 3;
      _b.set(pose[po] + dx, pose[po + 1] + dy, pose[po + 2]);
      _d.subVectors(_a, _b);
      const len = _d.length();
      if (len < 1e-6) _q.identity();
      else _q.setFromUnitVectors(Y_AXIS, _d.divideScalar(len));
      _s.set(radius, Math.max(len, 1e-6), radius);
      _m.compose(_a.add(_b).multiplyScalar(0.5), _q, _s);
      this.bones.setMatrixAt(this.nb, _m);
      this.bones.setColorAt(this.nb, colors[j]);
      this.nb++;
    }
  }

  end(): void {
    for (const [m, n] of [[this.bones, this.nb], [this.joints, this.nj]] as const) {
      m.count = n;
      m.instanceMatrix.needsUpdate = true;
      if (m.instanceColor) m.instanceColor.needsUpdate = true;
    }
  }

  addTo(o: THREE.Object3D): void {
    o.add(this.bones, this.joints);
  }

  dispose(): void {
    for (const m of [this.bones, this.joints]) {
      m.removeFromParent();
      m.geometry.dispose();
      m.dispose();
    }
  }
}

/**
 * Soft contact shadows without a shadow map: a blurred dark disc on the floor
 * under each foot and under the root of every skeleton drawn, darker and
 * tighter the closer the joint is to the floor (one instanced quad each).
 */
class BlobShadows {
  readonly mesh: THREE.InstancedMesh;
  private strength: THREE.InstancedBufferAttribute;
  private n = 0;

  constructor(readonly capacity: number) {
    const geo = new THREE.PlaneGeometry(1, 1);
    this.strength = new THREE.InstancedBufferAttribute(new Float32Array(capacity), 1);
    this.strength.setUsage(THREE.DynamicDrawUsage);
    geo.setAttribute('strength', this.strength);
    const mat = new THREE.ShaderMaterial({
      transparent: true,
      depthWrite: false,
      uniforms: { color: { value: new THREE.Color(0x1d2127) } },
      vertexShader: 'attribute float strength; varying vec2 vUv; varying float vS;\nvoid main() { vUv = uv * 2.0 - 1.0; vS = strength; gl_Position = projectionMatrix * modelViewMatrix * instanceMatrix * vec4(position, 1.0); }',
      fragmentShader: 'uniform vec3 color; varying vec2 vUv; varying float vS;\nvoid main() { float r = length(vUv); float a = vS * pow(max(0.0, 1.0 - r), 1.7); gl_FragColor = vec4(color, a);\n#include <colorspace_fragment>\n}',
    });
    this.mesh = new THREE.InstancedMesh(geo, mat, capacity);
    this.mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    this.mesh.frustumCulled = false;
    this.mesh.renderOrder = -1;
    this.mesh.count = 0;
  }

  begin(): void {
    this.n = 0;
  }

  /** A disc at (x, y) on the floor z = `floor`, for a joint `h` metres above it. */
  add(x: number, y: number, floor: number, h: number, size: number, strength: number, reach: number): void {
    if (this.n >= this.capacity) return;
    const k = Math.max(0, 1 - Math.max(0, h) / reach);
    if (k <= 0.01) return;
    const d = size * (1 + 1.6 * (1 - k));
    _m.makeScale(d, d, 1).setPosition(x, y, floor + 0.003);
    this.mesh.setMatrixAt(this.n, _m);
    this.strength.setX(this.n, strength * k * k);
    this.n++;
  }

  end(): void {
    this.mesh.count = this.n;
    this.mesh.instanceMatrix.needsUpdate = true;
    this.strength.needsUpdate = true;
  }

  dispose(): void {
    this.mesh.removeFromParent();
    this.mesh.geometry.dispose();
    (this.mesh.material as THREE.Material).dispose();
    this.mesh.dispose();
  }
}

/** Which WebGL implementation this browser gives (a throwaway context). */
function probeWebGl(): { software: boolean; renderer: string } {
  try {
    const c = document.createElement('canvas');
    const gl = (c.getContext('webgl2') ?? c.getContext('webgl')) as WebGLRenderingContext | null;
    if (!gl) return { software: false, renderer: 'none' };
    const ext = gl.getExtension('WEBGL_debug_renderer_info');
    const renderer = String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER) ?? '');
    gl.getExtension('WEBGL_lose_context')?.loseContext();
    return { software: /swiftshader|llvmpipe|softpipe|software/i.test(renderer), renderer };
  } catch {
    return { software: false, renderer: 'unknown' };
  }
}

/** Distance from p to the segment ab (2D). */
function segDist(px: number, py: number, ax: number, ay: number, bx: number, by: number): number {
  const vx = bx - ax, vy = by - ay;
  const l2 = vx * vx + vy * vy;
  const t = l2 > 0 ? Math.max(0, Math.min(1, ((px - ax) * vx + (py - ay) * vy) / l2)) : 0;
  return Math.hypot(px - ax - t * vx, py - ay - t * vy);
}

export interface ViewCallbacks {
  /** A sample was clicked (null: empty space). */
  select(k: number | null): void;
  /** The pose editor changed the pose; `begin` marks the start of a drag (for undo). */
  editPose(pose: Float32Array, begin: boolean): void;
  editActive(j: number | null): void;
}

/** What the view read from the state the last time it drew (it draws again when one of these changes). */
const sceneOf = (s: AppState) => [s.manifest, s.track, s.selected, s.layout, s.showGt, s.editor, s.teach.open, s.teach.data, s.teach.step, s.target, s.settings.mode];

export class View {
  readonly renderer: THREE.WebGLRenderer;
  private scene = new THREE.Scene();
  private camera = new THREE.PerspectiveCamera(38, 1, 0.1, 120);
  private controls: OrbitControls;
  private world = new THREE.Group();
  private solidMat = new THREE.MeshStandardMaterial({ roughness: 0.55, metalness: 0.0 });
  private dimMat = new THREE.MeshStandardMaterial({ roughness: 0.7, metalness: 0.0, transparent: true, opacity: 0.35, depthWrite: false });
  private ghostMat = new THREE.MeshStandardMaterial({ roughness: 0.7, metalness: 0.0, transparent: true, opacity: 0.28, depthWrite: false });
  private editorMat = new THREE.MeshStandardMaterial({ roughness: 0.45, metalness: 0.0 });
  private main: SkeletonBatch | null = null;
  private dim: SkeletonBatch | null = null;
  private ghosts: SkeletonBatch | null = null;
  private editor: SkeletonBatch | null = null;
  private shadows = new BlobShadows(4 * (MAX_SAMPLES + 4));
  private feet: number[] = [];
  private colors = { obs: [] as THREE.Color[], continued: [] as THREE.Color[], gt: [] as THREE.Color[], target: [] as THREE.Color[], editor: [] as THREE.Color[] };
  /** Per sample: its joints' colours, full and dimmed. */
  private sampleColors: { full: THREE.Color[]; dim: THREE.Color[] }[] = [];
  private manifestId = '';
  private labels: HTMLDivElement[] = [];
  private labelLayer: HTMLDivElement;
  private raycaster = new THREE.Raycaster();
  private pointer = new THREE.Vector2();
  private down: { x: number; y: number; id: number } | null = null;
  private drag: { joint: number; plane: THREE.Plane } | null = null;
  private fitKey = '';
  private drawn: { cells: Cell[]; layout: string; rects: Rect[]; frame: number; items: Drawn[]; selected: number | null } = { cells: [], layout: 'overlay', rects: [], frame: -1, items: [], selected: null };
  /** Direction (xy) along which the end poses stand: the camera's right when the layout was entered. */
  private endAxis: [number, number] = [1, 0];
  private resizeObs: ResizeObserver;
  private state: AppState | null = null;
  private scene0: unknown[] = [];
  private lastSize = { w: 0, h: 0 };
  /** A software rasteriser (SwiftShader, llvmpipe) runs on the CPU: draw fewer frames, without MSAA. */
  readonly software: boolean;
  readonly rendererName: string;
  private dirty = true;
  private lastFrame = -1;
  private lastRender = 0;
  /** Frames drawn, and the main-thread time spent drawing them (ms), for the tests and the bench. */
  readonly stats = { draws: 0, drawMs: 0 };
  /** The preset the camera was last put in ('' after an orbit). */
  private preset: CameraPreset | '' = 'reset';
  private editorOpen = false;
  private beforeEditor: { pos: THREE.Vector3; target: THREE.Vector3 } | null = null;
  private pendingPreset: CameraPreset | null = null;
  private toolbar: HTMLElement | null;
  private pixelRatio = 1;
  /** The selection the last click asked for, until the state has it. */
  private asked: number | null | undefined = undefined;

  constructor(private container: HTMLElement, private cb: ViewCallbacks) {
    const gl = probeWebGl();
    this.software = gl.software;
    this.rendererName = gl.renderer;
    this.renderer = new THREE.WebGLRenderer({ antialias: !gl.software, powerPreference: 'high-performance' });
    this.pixelRatio = gl.software ? 1 : Math.min(window.devicePixelRatio || 1, 2);
    this.renderer.setPixelRatio(this.pixelRatio);
    this.renderer.domElement.dataset.testid = 'canvas';
    container.prepend(this.renderer.domElement);
    this.labelLayer = document.createElement('div');
    this.labelLayer.className = 'labels';
    this.renderer.domElement.after(this.labelLayer);

    this.scene.background = new THREE.Color(PALETTE.background);
    this.scene.fog = new THREE.Fog(PALETTE.background, 14, 40);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(2.6, -4.2, 1.9);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, 0, 0.9);
    this.controls.enableDamping = true;
    this.controls.dampingFactor = 0.12;
    this.controls.maxPolarAngle = Math.PI * 0.495;
    this.controls.minDistance = 0.6;
    this.controls.maxDistance = 40;
    this.controls.addEventListener('start', () => { this.preset = ''; });

    this.scene.add(new THREE.HemisphereLight(0xffffff, 0xb0b4ba, 1.7));
    const light = new THREE.DirectionalLight(0xffffff, 1.6);
    light.position.set(3, -4, 8);
    this.scene.add(light, light.target);

    // the floor: a plane whose shader draws a 0.5 m grid with a darker line every 2 m (anti-aliased, fading into the fog);
    // in the shader, not as lines: a software rasteriser drops lines that reach behind the camera
    const floor = new THREE.Mesh(new THREE.PlaneGeometry(80, 80), new THREE.ShaderMaterial({
      uniforms: {
        base: { value: new THREE.Color(0xe4e6e9) }, minor: { value: new THREE.Color(0xc4c9d0) }, major: { value: new THREE.Color(0x9fa6b0) },
        fogC: { value: new THREE.Color(PALETTE.background) }, fogNear: { value: 12 }, fogFar: { value: 38 },
      },
      vertexShader: 'varying vec2 vP; varying float vD;\nvoid main() { vP = (modelMatrix * vec4(position, 1.0)).xy; vec4 mv = modelViewMatrix * vec4(position, 1.0); vD = -mv.z; gl_Position = projectionMatrix * mv; }',
      fragmentShader: [
        'uniform vec3 base; uniform vec3 minor; uniform vec3 major; uniform vec3 fogC; uniform float fogNear; uniform float fogFar; varying vec2 vP; varying float vD;',
        'float line(vec2 p, float s, float w) { vec2 q = p / s; vec2 g = abs(fract(q - 0.5) - 0.5) / (fwidth(q) * w); return 1.0 - min(min(g.x, g.y), 1.0); }',
        'void main() {',
        '  vec3 c = mix(base, minor, line(vP, 0.5, 1.0));',
        '  c = mix(c, major, line(vP, 2.0, 1.4));',
        '  gl_FragColor = vec4(mix(c, fogC, smoothstep(fogNear, fogFar, vD)), 1.0);',
        '  #include <colorspace_fragment>',
        '}',
      ].join('\n'),
      depthWrite: false,
    }));
    floor.renderOrder = -3;
    floor.position.z = -0.002;
    this.scene.add(floor);
    this.world.add(this.shadows.mesh);
    this.scene.add(this.world);

    const el = this.renderer.domElement;
    el.addEventListener('pointerdown', this.onDown);
    el.addEventListener('pointermove', this.onMove);
    el.addEventListener('pointerup', this.onUp);
    el.addEventListener('pointercancel', this.onUp);
    document.addEventListener('keydown', this.onKey);
    this.toolbar = container.querySelector('[data-camera-bar]');
    this.toolbar?.addEventListener('click', this.onToolbar);
    this.resizeObs = new ResizeObserver(() => this.resize());
    this.resizeObs.observe(container);
    this.resize();
  }

  private resize(): void {
    const w = Math.max(1, this.container.clientWidth), h = Math.max(1, this.container.clientHeight);
    if (w === this.lastSize.w && h === this.lastSize.h) return;
    this.lastSize = { w, h };
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  private setupSkeleton(m: Manifest): void {
    if (this.manifestId === m.id && this.main) return;
    for (const b of [this.main, this.dim, this.ghosts, this.editor]) b?.dispose();
    this.manifestId = m.id;
    const sides: Side[] = m.joints.map(jointSide);
    const per = (pal: { left: number; right: number; centre: number }) => sides.map((s) => new THREE.Color(pal[s]));
    this.colors.obs = per(PALETTE.obs);
    this.colors.continued = per(PALETTE.continued);
    this.colors.gt = sides.map(() => new THREE.Color(PALETTE.gt));
    this.colors.target = sides.map(() => new THREE.Color(PALETTE.target));
    this.colors.editor = per(PALETTE.editor);
    this.sampleColors = Array.from({ length: MAX_SAMPLES }, (_, k) => {
      const full = sides.map((s) => new THREE.Color(sideShade(sampleColor(k), s)));
      return { full, dim: full.map((c) => c.clone().lerp(_bg, 0.35)) };
    });
    // feet: joints named foot/toe/ankle, else the leaves in the lower half of the rest pose
    const named = m.joints.map((n, j) => (/foot|toe|ankle/i.test(n) ? j : -1)).filter((j) => j >= 0);
    const leaves = m.joints.map((_, j) => j).filter((j) => !m.parents.includes(j) && /leg|knee|hip|foot|toe|ankle|shin/i.test(m.joints[m.parents[j]] ?? ''));
    this.feet = named.length ? named : leaves;
    this.main = new SkeletonBatch(MAX_SAMPLES + 2, m.parents, this.solidMat);
    this.dim = new SkeletonBatch(MAX_SAMPLES, m.parents, this.dimMat);
    this.ghosts = new SkeletonBatch(2 * MAX_SAMPLES + 2, m.parents, this.ghostMat);
    this.editor = new SkeletonBatch(1, m.parents, this.editorMat, 2.1);
    this.main.addTo(this.world);
    this.dim.addTo(this.world);
    this.ghosts.addTo(this.world);
    this.editor.addTo(this.world);
  }

  /** Where each sample stands (metres, relative to the root): overlay all at 0; end poses in rows across the view. */
  private cells(layout: AppState['layout'], K: number): Cell[] {
    if (layout !== 'end' || K <= 1) return Array.from({ length: Math.max(K, 1) }, () => ({ x: 0, y: 0 }));
    const per = Math.min(K, 10), rows = Math.ceil(K / per), sp = 0.8;
    const [rx, ry] = this.endAxis;
    return Array.from({ length: K }, (_, i) => {
      const u = ((i % per) - (per - 1) / 2) * sp + (Math.floor(i / per) % 2) * sp * 0.5;
      const v = (Math.floor(i / per) - (rows - 1) / 2) * 1.3; // rows go away from the camera
      return { x: rx * u - ry * v, y: ry * u + rx * v };
    });
  }

  /** Grid of small views: K viewport rectangles (CSS pixels, top-left origin) that keep figures about 0.7 wide per 1 high. */
  private gridRects(K: number): Rect[] {
    const W = this.lastSize.w, H = this.lastSize.h;
    let best = { cols: 1, score: -1 };
    for (let cols = 1; cols <= K; cols++) {
      const rows = Math.ceil(K / cols);
      const score = Math.min(W / cols / 0.7, H / rows);
      if (score > best.score) best = { cols, score };
    }
    const cols = best.cols, rows = Math.ceil(K / cols);
    const w = Math.floor(W / cols), h = Math.floor(H / rows);
    const x0 = Math.floor((W - w * cols) / 2);
    return Array.from({ length: K }, (_, k) => ({ x: x0 + (k % cols) * w, y: Math.floor(k / cols) * h, w, h }));
  }

  /**
   * How far what the view shows reaches from the track's root: the horizontal
   * radius and the heights above the floor, over the history's last frame, every
   * sample's frames and the ground truth (sampled every 4th frame).
   */
  private extent(t: Track): { r: number; lo: number; hi: number } {
    let r = 0.5, lo = 0, hi = 1.8;
    const scan = (a: ArrayLike<number>, frames: number, step: number) => {
      const S = t.J * 3;
      for (let f = 0; f < frames; f += step) {
        for (let j = 0; j < t.J; j++) {
          const o = f * S + j * 3;
          r = Math.max(r, Math.hypot(a[o] - t.root[0], a[o + 1] - t.root[1]));
          const z = a[o + 2] - t.floor;
          lo = Math.min(lo, z);
          hi = Math.max(hi, z);
        }
      }
    };
    scan(t.history.subarray((t.T - 1) * t.J * 3), 1, 1);
    if (t.samples) scan(t.samples.world, t.samples.K * t.N, 4);
    if (t.gt) scan(t.gt, t.gt.length / (t.J * 3), 4);
    return { r: Math.min(r, 3), lo: Math.max(lo, -1), hi: Math.min(hi, 3) };
  }

  /**
   * Move the camera so the cells fit, keeping its viewing direction: `fx`, `fy`
   * are the fractions of the frame's width and height the skeletons may use
   * (the teaching view's panel covers the rest).
   */
  private fit(cells: Cell[], ext: { r: number; lo: number; hi: number }, aspect = this.camera.aspect, fx = 1, fy = 1): void {
    const dir = _d.subVectors(this.camera.position, this.controls.target).normalize();
    if (!isFinite(dir.x) || dir.lengthSq() < 0.5) dir.copy(DEFAULT_DIR);
    const right = new THREE.Vector3().crossVectors(Z_AXIS, dir);
    if (right.lengthSq() < 1e-8) right.set(1, 0, 0);
    right.normalize();
    const horiz = new THREE.Vector3(dir.x, dir.y, 0);
    if (horiz.lengthSq() > 1e-8) horiz.normalize();
    let wr = 0, depth = 0;
    for (const c of cells) {
      wr = Math.max(wr, Math.abs(c.x * right.x + c.y * right.y));
      depth = Math.max(depth, Math.abs(c.x * horiz.x + c.y * horiz.y));
    }
    const m = 0.1;
    const elev = Math.asin(Math.max(-1, Math.min(1, dir.z)));
    const halfH = ((ext.hi - ext.lo) / 2 + m) * Math.cos(elev) + (ext.r + depth) * Math.abs(Math.sin(elev));
    const halfW = wr + ext.r + m;
    const tv = Math.tan(THREE.MathUtils.degToRad(this.camera.fov / 2));
    const dist = Math.max(halfH / (tv * fy), halfW / (tv * aspect * fx)) * 1.04 + ext.r + depth;
    this.controls.target.set(0, 0, (ext.hi + ext.lo) / 2);
    this.camera.position.copy(this.controls.target).addScaledVector(dir, Math.min(dist, this.controls.maxDistance));
  }

  /** The facing of a pose [J][3] at `off`: forward (the way its chest points) and left, horizontal unit vectors. */
  private facing(s: AppState, pose: ArrayLike<number> | null, off = 0): { fwd: THREE.Vector3; left: THREE.Vector3 } {
    const m = s.manifest;
    const left = new THREE.Vector3(1, 0, 0);
    if (m && pose) {
      const sides = m.joints.map(jointSide);
      const sum = { left: [0, 0, 0], right: [0, 0, 0] } as Record<'left' | 'right', number[]>;
      const n = { left: 0, right: 0 };
      sides.forEach((sd, j) => {
        if (sd === 'centre') return;
        for (let d = 0; d < 3; d++) sum[sd][d] += pose[off + j * 3 + d];
        n[sd]++;
      });
      if (n.left && n.right) {
        left.set(sum.left[0] / n.left - sum.right[0] / n.right, sum.left[1] / n.left - sum.right[1] / n.right, 0);
        if (left.lengthSq() < 1e-8) left.set(1, 0, 0);
        left.normalize();
      }
    }
    // left x up = forward (left = +x, facing -y, z up)
    return { fwd: new THREE.Vector3().crossVectors(left, Z_AXIS).normalize(), left };
  }

  /** The pose the presets face: the editor's pose, else the frame on screen (the highlighted sample's, or the history's). */
  private presetPose(s: AppState): { pose: ArrayLike<number>; off: number } | null {
    if (s.editor.open && s.editor.pose) return { pose: s.editor.pose, off: 0 };
    const t = s.track;
    if (!t) return null;
    const f = Math.floor(playhead.frame), S = t.J * 3;
    if (t.samples && f >= t.T) {
      const i = Math.min(t.N - 1, f - (t.T - t.H));
      return { pose: t.samples.world, off: ((s.selected ?? 0) * t.N + i) * S };
    }
    return { pose: t.history, off: Math.max(0, Math.min(t.T - 1, f)) * S };
  }

  /** Put the camera in front of, beside (the figure's left) or above the figure, or back to the default view; then fit. */
  setCamera(p: CameraPreset): void {
    const s = this.state;
    if (!s) {
      this.pendingPreset = p;
      return;
    }
    const pp = this.presetPose(s);
    const { fwd, left } = this.facing(s, pp?.pose ?? null, pp?.off ?? 0);
    const dir = p === 'front' ? fwd.clone().addScaledVector(Z_AXIS, 0.12)
      : p === 'side' ? left.clone().addScaledVector(Z_AXIS, 0.12)
        : p === 'top' ? Z_AXIS.clone().addScaledVector(fwd, -0.04)
          : DEFAULT_DIR.clone();
    dir.normalize();
    const dist = Math.max(1, this.camera.position.distanceTo(this.controls.target));
    this.camera.position.copy(this.controls.target).addScaledVector(dir, dist);
    this.controls.update();
    this.fitKey = '';
    this.preset = p;
    this.dirty = true;
  }

  /** The camera as the tests read it: preset, the direction it looks from (unit, target to camera), target. */
  cameraInfo(): { preset: string; dir: number[]; target: number[]; distance: number } {
    const d = _d.subVectors(this.camera.position, this.controls.target);
    const distance = d.length();
    d.normalize();
    return { preset: this.preset, dir: [d.x, d.y, d.z], target: this.controls.target.toArray(), distance };
  }

  /** Draw the state at the playhead, when anything it shows changed (state it reads, frame, camera, size). */
  update(s: AppState): void {
    const moved = this.controls.update();
    const f = Math.floor(playhead.frame);
    const scene = sceneOf(s);
    const changed = scene.some((v, i) => v !== this.scene0[i]);
    if (s !== this.state) this.asked = undefined;
    this.state = s;
    if (this.pendingPreset && s.track) {
      const p = this.pendingPreset;
      this.pendingPreset = null;
      this.setCamera(p);
    }
    // the pose editor opens on a front view (left and right limbs apart); closing it restores the camera
    if (s.editor.open !== this.editorOpen) {
      this.editorOpen = s.editor.open;
      if (s.editor.open) {
        this.beforeEditor = { pos: this.camera.position.clone(), target: this.controls.target.clone() };
        this.setCamera('front');
      } else if (this.beforeEditor) {
        this.camera.position.copy(this.beforeEditor.pos);
        this.controls.target.copy(this.beforeEditor.target);
        this.beforeEditor = null;
        this.preset = '';
      }
    }
    // while the worker samples, playback alone does not draw (the CPU goes to the network)
    const busy = s.status === 'sampling' || s.teach.busy;
    const frameMoved = f !== this.lastFrame && (!busy || recording.active);
    if (moved || changed || frameMoved || recording.redraw) this.dirty = true;
    recording.redraw = false;
    // a recording draws a smaller buffer (the encoder reads every frame back)
    const ratio = recording.active ? Math.min(this.pixelRatio, recording.maxWidth / this.lastSize.w) : this.pixelRatio;
    if (ratio !== this.renderer.getPixelRatio()) {
      this.renderer.setPixelRatio(ratio);
      this.renderer.setSize(this.lastSize.w, this.lastSize.h, false);
      this.dirty = true;
    }
    if (!this.dirty) return;
    const now = performance.now();
    if (this.software && !recording.active && !changed && now - this.lastRender < 100) return; // drawn on a later frame
    this.dirty = false;
    this.scene0 = scene;
    this.lastFrame = f;
    this.lastRender = now;
    this.draw(s, f);
    this.stats.draws++;
    this.stats.drawMs += performance.now() - now;
  }

  private draw(s: AppState, f: number): void {
    const m = s.manifest, t = s.track;
    if (m) this.setupSkeleton(m);
    if (!m || !t || t.J !== m.joints.length || !this.main) {
      for (const b of [this.main, this.dim, this.ghosts, this.editor]) { b?.begin(); b?.end(); }
      this.shadows.begin();
      this.shadows.end();
      this.drawn = { cells: [], layout: 'overlay', rects: [], frame: f, items: [], selected: null };
      this.hideLabels(0);
      this.renderer.render(this.scene, this.camera);
      return;
    }
    this.world.position.set(-t.root[0], -t.root[1], -t.floor);
    const teach = s.teach.open && s.teach.data && !s.editor.open ? s.teach.data : null;
    if (teach) return this.drawTeach(s, t, teach, f);
    const sm = t.samples;
    const K = sm?.K ?? 0;
    const layout = s.editor.open ? 'overlay' : sm ? s.layout : 'overlay';
    const grid = layout === 'grid' && K > 1;
    const key = `${m.id}|${layout}|${K}|${t.history.length}|${t.root.join(',')}|${grid ? `${this.lastSize.w}x${this.lastSize.h}` : ''}`;
    const refit = key !== this.fitKey;
    if (refit && layout === 'end') {
      const dir = _d.subVectors(this.camera.position, this.controls.target);
      const r = new THREE.Vector3().crossVectors(Z_AXIS, dir).normalize();
      this.endAxis = isFinite(r.x) && r.lengthSq() > 0.5 ? [r.x, r.y] : [1, 0];
    }
    const cells = grid ? [{ x: 0, y: 0 }] : this.cells(layout, sm ? K : 1);
    const rects = grid ? this.gridRects(K) : [];
    if (refit) {
      this.fitKey = key;
      this.fit(cells, this.extent(t), grid ? rects[0].w / rects[0].h : this.camera.aspect);
    }
    const sel = s.selected !== null && sm && s.selected < K ? s.selected : null;
    const items: Drawn[] = [];
    if (grid) {
      const W = this.lastSize.w, H = this.lastSize.h;
      const aspect = this.camera.aspect;
      this.renderer.setScissorTest(true);
      rects.forEach((rc, k) => {
        items.push(...this.fill(s, t, f, [{ x: 0, y: 0 }], 'grid', sel, k).map((d) => ({ ...d, cell: k })));
        this.renderer.setViewport(rc.x, H - rc.y - rc.h, rc.w, rc.h);
        this.renderer.setScissor(rc.x, H - rc.y - rc.h, rc.w, rc.h);
        this.camera.aspect = rc.w / rc.h;
        this.camera.updateProjectionMatrix();
        this.renderer.render(this.scene, this.camera);
      });
      this.renderer.setScissorTest(false);
      this.renderer.setViewport(0, 0, W, H);
      this.camera.aspect = aspect;
      this.camera.updateProjectionMatrix();
    } else {
      items.push(...this.fill(s, t, f, cells, layout, sel, null));
      this.renderer.render(this.scene, this.camera);
    }
    this.drawn = { cells, layout, rects, frame: f, items, selected: sel };
    this.controls.enabled = !this.drag;
    this.drawLabels(s, t, cells, layout, rects);
  }

  /** The teaching view: the four branches of one traced sample side by side, at the playhead's frame of the window. */
  private drawTeach(s: AppState, t: Track, d: TeachData, f: number): void {
    const W = this.lastSize.w, Hh = this.lastSize.h;
    // the part of the canvas the teaching panel leaves free: left of it (wide screens) or above it (phones)
    const free = { x: 0, y: 0, w: W, h: Hh };
    const panel = document.getElementById('teach-panel');
    if (panel && !panel.hidden) {
      const pr = panel.getBoundingClientRect(), cr = this.renderer.domElement.getBoundingClientRect();
      const px = pr.left - cr.left, py = pr.top - cr.top;
      if (px > W * 0.4) free.w = Math.max(80, px - 8);
      else if (py > Hh * 0.25) free.h = Math.max(80, py - 8);
    }
    const key = `${s.manifest!.id}|teach|${t.root.join(',')}|${W}x${Hh}|${free.w}x${free.h}`;
    const refit = key !== this.fitKey;
    if (refit) {
      const dir = _d.subVectors(this.camera.position, this.controls.target);
      const r = new THREE.Vector3().crossVectors(Z_AXIS, dir).normalize();
      this.endAxis = isFinite(r.x) && r.lengthSq() > 0.5 ? [r.x, r.y] : [1, 0];
    }
    const [rx, ry] = this.endAxis;
    const sp = 1.2;
    const cells = BRANCHES.map((_, i) => ({ x: rx * (i - 1.5) * sp, y: ry * (i - 1.5) * sp }));
    // a virtual frame larger by the panel, of which the canvas shows a part: the scene's centre sits in the middle of the free part
    const Fw = W + (W - free.w), Fh = Hh + (Hh - free.h);
    const aspect = this.camera.aspect;
    this.camera.aspect = Fw / Fh;
    this.camera.setViewOffset(Fw, Fh, Fw - W, Fh - Hh, W, Hh);
    if (refit) {
      this.fitKey = key;
      this.fit(cells, { r: 0.55, lo: 0, hi: 1.8 }, Fw / Fh, free.w / Fw, free.h / Fh);
    }
    const main = this.main!, dim = this.dim!, ghosts = this.ghosts!, editor = this.editor!;
    for (const b of [main, dim, ghosts, editor]) b.begin();
    this.shadows.begin();
    const poses = teachPoses(d, s.teach.step);
    const i = Math.max(0, Math.min(d.N - 1, f - (t.T - t.H)));
    const S = t.J * 3;
    const items: Drawn[] = [];
    poses.forEach((p, b) => {
      main.add(p, i * S, i < d.H ? this.colors.obs : this.sampleColors[0].full, R, cells[b].x, cells[b].y);
      this.shadow(t, p, i * S, cells[b].x, cells[b].y, 1);
      items.push({ id: -2, kind: 'teach', pose: p, off: i * S, dx: cells[b].x, dy: cells[b].y, cell: -1 });
      if (d.mode === 'switch' && s.target) ghosts.add(s.target, 0, this.colors.target, R, cells[b].x, cells[b].y);
    });
    for (const b of [main, dim, ghosts, editor]) b.end();
    this.shadows.end();
    this.renderer.render(this.scene, this.camera);
    this.drawn = { cells, layout: 'teach', rects: [], frame: f, items, selected: null };
    this.controls.enabled = true;
    // the labels: centred over each skeleton, as wide as the gap between neighbours allows (they wrap, never overlap)
    const xs = cells.map((c) => {
      _a.set(t.root[0] + c.x, t.root[1] + c.y, t.floor + 1.95).add(this.world.position).project(this.camera);
      return { x: ((_a.x + 1) / 2) * W, y: ((1 - _a.y) / 2) * Hh, z: _a.z };
    });
    const gap = Math.min(...xs.slice(1).map((p, k) => Math.abs(p.x - xs[k].x)));
    const width = Math.max(56, Math.min(170, gap - 6));
    cells.forEach((_, k) => {
      const el = this.label(k);
      el.className = 'label teach-label';
      el.style.height = '';
      el.style.width = `${Math.floor(width)}px`;
      el.style.borderColor = '';
      if (el.dataset.key !== `${k}`) {
        el.dataset.key = `${k}`;
        const b = document.createElement('b');
        b.textContent = `${k + 1} · ${BRANCHES[k].short}`;
        const eq = document.createElement('span');
        eq.textContent = BRANCHES[k].eq;
        el.replaceChildren(b, eq);
      }
      const p = xs[k];
      el.style.display = p.z < 1 ? '' : 'none';
      const x = Math.max(width / 2 + 2, Math.min(W - width / 2 - 2, p.x));
      // below the camera buttons, inside the view
      const y = Math.max(40 + el.offsetHeight, p.y);
      el.style.transform = `translate(${x}px, ${y}px) translate(-50%, -100%)`;
    });
    this.hideLabels(cells.length);
    this.camera.clearViewOffset();
    this.camera.aspect = aspect;
    this.camera.updateProjectionMatrix();
  }

  /** Contact shadows of one pose: under each foot and the root. `k` scales their darkness. */
  private shadow(t: Track, pose: ArrayLike<number>, off: number, dx: number, dy: number, k: number): void {
    const fl = t.floor;
    for (const j of this.feet) {
      const o = off + j * 3;
      this.shadows.add(pose[o] + dx, pose[o + 1] + dy, fl, pose[o + 2] - fl, 0.17, 0.6 * k, 0.35);
    }
    this.shadows.add(pose[off] + dx, pose[off + 1] + dy, fl, pose[off + 2] - fl - 0.9, 0.5, 0.14 * k, 1.2);
  }

  /** Fill the batches with what one view shows; `only` limits it to one sample (grid cells). Returns what was drawn. */
  private fill(s: AppState, t: Track, f: number, cells: Cell[], layout: string, sel: number | null, only: number | null): Drawn[] {
    const main = this.main!, dim = this.dim!, ghosts = this.ghosts!, editor = this.editor!;
    for (const b of [main, dim, ghosts, editor]) b.begin();
    this.shadows.begin();
    const out: Drawn[] = [];
    const S = t.J * 3;
    const sm = t.samples;
    const off = t.T - t.H;
    const showTarget = !!s.target && (s.settings.mode === 'switch' || sm?.mode === 'switch');
    const ks = only !== null ? [only] : Array.from({ length: sm?.K ?? 0 }, (_, k) => k);
    const cellOf = (k: number) => cells[only !== null ? 0 : k] ?? cells[0];
    // overlaid samples stack their shadows: each gets a share, so that together they read about as one
    const stack = only === null && layout !== 'end' && ks.length > 1 ? ks.length ** -0.6 : 1;
    /** Sample k's frame at `o`: highlighted thicker, the others (when one is highlighted) thin and translucent. */
    const sample = (k: number, o: number, c: Cell) => {
      const col = this.sampleColors[k % MAX_SAMPLES];
      const dimmed = only === null && sel !== null && sel !== k;
      if (dimmed) dim.add(sm!.world, o, col.dim, R * 0.75, c.x, c.y);
      else main.add(sm!.world, o, col.full, only === null && sel === k ? R * 1.35 : R, c.x, c.y);
      this.shadow(t, sm!.world, o, c.x, c.y, (dimmed ? 0.35 : 1) * stack);
      out.push({ id: k, kind: 'sample', pose: sm!.world, off: o, dx: c.x, dy: c.y, cell: -1 });
    };
    const ghost = (kind: 'gt' | 'target', pose: ArrayLike<number>, o: number, c: Cell) => {
      ghosts.add(pose, o, kind === 'gt' ? this.colors.gt : this.colors.target, R, c.x, c.y);
      out.push({ id: -2, kind, pose, off: o, dx: c.x, dy: c.y, cell: -1 });
    };
    if (s.editor.open && s.editor.pose) {
      editor.add(s.editor.pose, 0, this.colors.editor.map((c, j) => (j === s.editor.active ? ACTIVE : c)), 0.026);
      this.shadow(t, s.editor.pose, 0, 0, 0, 1);
      out.push({ id: -2, kind: 'editor', pose: s.editor.pose, off: 0, dx: 0, dy: 0, cell: -1 });
      ghosts.add(t.history, (t.T - 1) * S, this.colors.gt, R * 0.8);
    } else if (layout === 'end' && sm) {
      for (const k of ks) {
        const c = cellOf(k);
        sample(k, (k * t.N + t.N - 1) * S, c);
        if (showTarget) ghost('target', s.target!, 0, c);
        else if (s.showGt && t.gt && t.gtFrames === t.N - t.H) ghost('gt', t.gt, (t.gtFrames - 1) * S, c);
      }
    } else if (!sm || f < t.T) {
      const i = Math.max(0, Math.min(t.T - 1, f));
      main.add(t.history, i * S, i < t.observed ? this.colors.obs : this.colors.continued, R);
      this.shadow(t, t.history, i * S, 0, 0, 1);
      out.push({ id: -1, kind: 'history', pose: t.history, off: i * S, dx: 0, dy: 0, cell: -1 });
      if (showTarget) ghost('target', s.target!, 0, { x: 0, y: 0 });
    } else {
      const i = Math.min(t.N - 1, f - off);
      for (const k of ks) sample(k, (k * t.N + i) * S, cellOf(k));
      // the real continuation while the clip has it (a short clip's ends before the prediction does)
      if (s.showGt && t.gt && f - t.T < t.gtFrames) ghost('gt', t.gt, Math.max(0, f - t.T) * S, { x: 0, y: 0 });
      if (showTarget) ghost('target', s.target!, 0, { x: 0, y: 0 });
    }
    for (const b of [main, dim, ghosts, editor]) b.end();
    this.shadows.end();
    return out;
  }

  private label(k: number): HTMLDivElement {
    let el = this.labels[k];
    if (!el) {
      el = document.createElement('div');
      this.labelLayer.appendChild(el);
      this.labels[k] = el;
    }
    return el;
  }

  private drawLabels(s: AppState, t: Track, cells: Cell[], layout: string, rects: Rect[]): void {
    const sm = t.samples;
    if (!sm || layout === 'overlay' || s.editor.open) return this.hideLabels(0);
    const w = this.lastSize.w, h = this.lastSize.h;
    const n = rects.length || cells.length;
    for (let k = 0; k < n; k++) {
      const el = this.label(k);
      if (el.dataset.key !== `#${k}`) {
        el.dataset.key = `#${k}`;
        el.textContent = `#${k + 1}`;
      }
      el.style.borderColor = `#${sampleColor(k).toString(16).padStart(6, '0')}`;
      if (rects.length) {
        const rc = rects[k];
        el.className = `cell${s.selected === k ? ' selected' : ''}`;
        el.style.transform = `translate(${rc.x}px, ${rc.y}px)`;
        el.style.width = `${rc.w}px`;
        el.style.height = `${rc.h}px`;
        el.style.display = '';
        continue;
      }
      el.className = `label${s.selected === k ? ' selected' : ''}`;
      el.style.width = el.style.height = '';
      const c = cells[k];
      _a.set(t.root[0] + c.x, t.root[1] + c.y, t.floor + 1.95).add(this.world.position).project(this.camera);
      el.style.display = _a.z < 1 ? '' : 'none';
      el.style.transform = `translate(${((_a.x + 1) / 2) * w}px, ${((1 - _a.y) / 2) * h}px) translate(-50%, -100%)`;
    }
    this.hideLabels(n);
  }

  private hideLabels(from: number): void {
    for (let i = from; i < this.labels.length; i++) this.labels[i].style.display = 'none';
  }

  /**
   * Canvas (CSS pixel) positions of the joints of everything drawn last, each
   * with its depth (NDC z): the camera of its grid cell, or the view's.
   */
  private screenJoints(it: Drawn): { x: number; y: number; z: number }[] {
    const J = this.main?.parents.length ?? 0;
    const W = this.lastSize.w, H = this.lastSize.h;
    const rc = it.cell >= 0 ? this.drawn.rects[it.cell] : { x: 0, y: 0, w: W, h: H };
    const aspect = this.camera.aspect;
    if (it.cell >= 0) {
      this.camera.aspect = rc.w / rc.h;
      this.camera.updateProjectionMatrix();
    }
    const out = [];
    for (let j = 0; j < J; j++) {
      const o = it.off + j * 3;
      _a.set(it.pose[o] + it.dx, it.pose[o + 1] + it.dy, it.pose[o + 2]).add(this.world.position).project(this.camera);
      out.push({ x: rc.x + ((_a.x + 1) / 2) * rc.w, y: rc.y + ((1 - _a.y) / 2) * rc.h, z: _a.z });
    }
    if (it.cell >= 0) {
      this.camera.aspect = aspect;
      this.camera.updateProjectionMatrix();
    }
    return out;
  }

  /**
   * The sample under a canvas point: the one whose drawn bones pass nearest to
   * it (within a few pixels of a bone's drawn thickness); between two about as
   * near, the one in front. null: none near.
   */
  private pick(x: number, y: number): number | null {
    const parents = this.main?.parents ?? [];
    let best: { id: number; d: number; z: number } | null = null;
    for (const it of this.drawn.items) {
      if (it.kind !== 'sample') continue;
      const js = this.screenJoints(it);
      let d = Infinity, z = 1;
      js.forEach((p, j) => {
        const q = parents[j] >= 0 ? js[parents[j]] : p;
        const dj = segDist(x, y, p.x, p.y, q.x, q.y);
        if (dj < d) {
          d = dj;
          z = Math.min(p.z, q.z);
        }
      });
      if (!best || d < best.d - 1.5 || (Math.abs(d - best.d) <= 1.5 && z < best.z)) best = { id: it.id, d, z };
    }
    return best && best.d <= 10 ? best.id : null;
  }

  private setPointer(e: PointerEvent): void {
    const rect = this.renderer.domElement.getBoundingClientRect();
    this.pointer.set(((e.clientX - rect.left) / rect.width) * 2 - 1, -((e.clientY - rect.top) / rect.height) * 2 + 1);
    this.raycaster.setFromCamera(this.pointer, this.camera);
  }

  private onDown = (e: PointerEvent): void => {
    this.down = { x: e.clientX, y: e.clientY, id: e.pointerId };
    const s = this.state;
    if (!s?.editor.open || !s.editor.pose || !this.editor || e.button !== 0) return;
    // the joint under the pointer: the nearest on screen within 14 px (the root stays put)
    const rect = this.renderer.domElement.getBoundingClientRect();
    const x = e.clientX - rect.left, y = e.clientY - rect.top;
    const js = this.screenJoints({ id: -2, kind: 'editor', pose: s.editor.pose, off: 0, dx: 0, dy: 0, cell: -1 });
    let joint = -1, bd = 14;
    js.forEach((p, j) => {
      const d = Math.hypot(p.x - x, p.y - y);
      if (j > 0 && d < bd) { bd = d; joint = j; }
    });
    if (joint < 0) return;
    const p = s.editor.pose;
    const wp = new THREE.Vector3(p[joint * 3], p[joint * 3 + 1], p[joint * 3 + 2]).add(this.world.position);
    const normal = this.camera.getWorldDirection(new THREE.Vector3());
    this.drag = { joint, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(normal, wp) };
    this.controls.enabled = false;
    this.renderer.domElement.setPointerCapture(e.pointerId);
    this.cb.editActive(joint);
    this.cb.editPose(p.slice(), true);
  };

  private onMove = (e: PointerEvent): void => {
    const s = this.state;
    if (!this.drag || !s?.editor.pose || !s.manifest) return;
    this.setPointer(e);
    const hit = this.raycaster.ray.intersectPlane(this.drag.plane, new THREE.Vector3());
    if (!hit) return;
    hit.sub(this.world.position);
    const pose = s.editor.pose.slice();
    rotateSubtree(pose, s.manifest.parents, this.drag.joint, [hit.x, hit.y, hit.z]);
    this.cb.editPose(pose, false);
  };

  private onUp = (e: PointerEvent): void => {
    if (this.drag) {
      this.drag = null;
      this.controls.enabled = true;
      this.cb.editActive(null);
      if (this.renderer.domElement.hasPointerCapture(e.pointerId)) this.renderer.domElement.releasePointerCapture(e.pointerId);
      this.down = null;
      return;
    }
    const d = this.down;
    this.down = null;
    if (!d || Math.hypot(e.clientX - d.x, e.clientY - d.y) > 5 || this.state?.editor.open || !this.main) return;
    const rect = this.renderer.domElement.getBoundingClientRect();
    const x = e.clientX - rect.left, y = e.clientY - rect.top;
    // a second click on the highlighted sample clears it (the selection this view last asked for counts, even before the state has it)
    const cur = this.asked !== undefined ? this.asked : this.state?.selected ?? null;
    const k = this.drawn.rects.length ? this.drawn.rects.findIndex((r) => x >= r.x && x < r.x + r.w && y >= r.y && y < r.y + r.h) : this.pick(x, y) ?? -1;
    this.asked = k >= 0 && k !== cur ? k : null;
    this.cb.select(this.asked);
  };

  private onKey = (e: KeyboardEvent): void => {
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const t = e.target as HTMLElement | null;
    if (t?.closest?.('input, select, textarea, [contenteditable]')) return;
    const p = PRESET_KEYS[e.key.toLowerCase()];
    if (!p) return;
    e.preventDefault();
    this.setCamera(p);
  };

  private onToolbar = (e: Event): void => {
    const b = (e.target as HTMLElement).closest<HTMLElement>('[data-camera]');
    if (b?.dataset.camera) this.setCamera(b.dataset.camera as CameraPreset);
  };

  /** Client (CSS pixel) position of a joint of the editor pose. */
  jointScreen(j: number): { x: number; y: number } | null {
    const s = this.state;
    const p = s?.editor.open ? s.editor.pose : null;
    if (!p) return null;
    _a.set(p[j * 3], p[j * 3 + 1], p[j * 3 + 2]).add(this.world.position).project(this.camera);
    const rect = this.renderer.domElement.getBoundingClientRect();
    return { x: rect.left + ((_a.x + 1) / 2) * rect.width, y: rect.top + ((1 - _a.y) / 2) * rect.height };
  }

  /** Project a world point (track coordinates) to client pixels. */
  project(p: ArrayLike<number>): { x: number; y: number } {
    _a.set(p[0], p[1], p[2]).add(this.world.position).project(this.camera);
    const rect = this.renderer.domElement.getBoundingClientRect();
    return { x: rect.left + ((_a.x + 1) / 2) * rect.width, y: rect.top + ((1 - _a.y) / 2) * rect.height };
  }

  /** Client position of sample k's root as drawn now (its place in the grid / end-pose layouts). */
  sampleScreen(k: number): { x: number; y: number } | null {
    const t = this.state?.track;
    const rc = this.drawn.rects[k];
    if (rc) {
      const rect = this.renderer.domElement.getBoundingClientRect();
      return { x: rect.left + rc.x + rc.w / 2, y: rect.top + rc.y + rc.h / 2 };
    }
    const c = this.drawn.cells[k] ?? this.drawn.cells[0];
    if (!t || !c) return null;
    return this.project([t.root[0] + c.x, t.root[1] + c.y, t.root[2]]);
  }

  /**
   * What the last drawn frame shows, for the tests: the layout, the frame, the
   * grid cells, and each skeleton's kind, id, colour (samples) and joints in
   * client pixels.
   */
  drawnInfo(): { layout: string; frame: number; selected: number | null; rects: Rect[]; canvas: Rect; skeletons: { kind: string; id: number; color: string | null; sides: { left: string; right: string } | null; style: string; cell: number; joints: { x: number; y: number }[] }[] } {
    const hex = (c: number) => `#${c.toString(16).padStart(6, '0')}`;
    const sel = this.drawn.selected;
    const cr = this.renderer.domElement.getBoundingClientRect();
    return {
      layout: this.drawn.layout,
      frame: this.drawn.frame,
      selected: sel,
      rects: this.drawn.rects.map((r) => ({ x: cr.left + r.x, y: cr.top + r.y, w: r.w, h: r.h })),
      canvas: { x: cr.left, y: cr.top, w: cr.width, h: cr.height },
      skeletons: this.drawn.items.map((it) => ({
        kind: it.kind,
        id: it.id,
        cell: it.cell,
        color: it.kind === 'sample' ? hex(sampleColor(it.id)) : null,
        sides: it.kind === 'sample' ? { left: hex(sideShade(sampleColor(it.id), 'left')), right: hex(sideShade(sampleColor(it.id), 'right')) } : null,
        style: it.kind !== 'sample' || it.cell >= 0 || sel === null ? 'normal' : sel === it.id ? 'highlighted' : 'dimmed',
        joints: this.screenJoints(it).map((p) => ({ x: cr.left + p.x, y: cr.top + p.y })),
      })),
    };
  }

  resetCamera(): void {
    this.setCamera('reset');
  }

  dispose(): void {
    this.resizeObs.disconnect();
    const el = this.renderer.domElement;
    el.removeEventListener('pointerdown', this.onDown);
    el.removeEventListener('pointermove', this.onMove);
    el.removeEventListener('pointerup', this.onUp);
    el.removeEventListener('pointercancel', this.onUp);
    document.removeEventListener('keydown', this.onKey);
    this.toolbar?.removeEventListener('click', this.onToolbar);
    for (const b of [this.main, this.dim, this.ghosts, this.editor]) b?.dispose();
    this.shadows.dispose();
    this.scene.traverse((o) => {
      const mesh = o as THREE.Mesh;
      if (mesh.geometry) mesh.geometry.dispose();
      const mat = mesh.material as THREE.Material | THREE.Material[] | undefined;
      if (Array.isArray(mat)) mat.forEach((x) => x.dispose());
      else mat?.dispose();
    });
    for (const mt of [this.solidMat, this.dimMat, this.ghostMat, this.editorMat]) mt.dispose();
    this.controls.dispose();
    this.renderer.dispose();
    el.remove();
    this.labelLayer.remove();
  }
}
