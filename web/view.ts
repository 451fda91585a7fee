/**
 * The 3D viewer (three.js, WebGL). It reads the app state and the playhead
 * every frame and draws them; it owns no app state. Skeletons are instanced
 * cylinders and spheres, allocated once per skeleton size and updated in place.
 * Colours follow the paper: the observation's left/right limbs red/black, the
 * predictions' green/purple.
 */
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import type { Manifest } from '../src/manifest';
import { type Side, jointSide, rotateSubtree } from './skeleton';
import { type AppState, playhead, type TeachData, type Track } from './state';
import { BRANCHES, teachPoses } from './teach';

const PALETTE = {
  obs: { left: 0xd62839, right: 0x202026, centre: 0x7a3a42 },
  pred: { left: 0x23a24d, right: 0x7e3fa3, centre: 0x44606e },
  gt: 0x7d8590,
  target: 0xf08c1a,
  editor: { left: 0xd62839, right: 0x202026, centre: 0x7a3a42 },
  active: 0xf08c1a,
  background: 0xf3f4f6,
};

const MAX_SAMPLES = 50;
const Y_AXIS = new THREE.Vector3(0, 1, 0);
const _a = new THREE.Vector3();
const _b = new THREE.Vector3();
const _d = new THREE.Vector3();
const _q = new THREE.Quaternion();
const _s = new THREE.Vector3();
const _m = new THREE.Matrix4();
const _c = new THREE.Color();
const _bg = new THREE.Color(PALETTE.background);
const ACTIVE = new THREE.Color(PALETTE.active);

/** Many skeletons of one joint layout as two instanced meshes. */
class SkeletonBatch {
  readonly bones: THREE.InstancedMesh;
  readonly joints: THREE.InstancedMesh;
  /** Pick id of each instance (sample index, -1 for the history, -2 not pickable). */
  readonly boneId: Int32Array;
  readonly jointId: Int32Array;
  readonly jointIndex: Int32Array;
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
    this.boneId = new Int32Array(capacity * (J - 1));
    this.jointId = new Int32Array(capacity * J);
    this.jointIndex = new Int32Array(capacity * J);
  }

  begin(): void {
    this.nb = 0;
    this.nj = 0;
  }

  /** One skeleton: pose [J][3] at `off`, shifted by (dx, dy), coloured per joint. */
  add(pose: ArrayLike<number>, off: number, colors: THREE.Color[], radius: number, id: number, dx = 0, dy = 0, shift?: ArrayLike<number>): void {
    const J = this.parents.length;
    if (this.nj + J > this.capacity * J) return;
    const sx = (shift?.[0] ?? 0) + dx, sy = (shift?.[1] ?? 0) + dy, sz = shift?.[2] ?? 0;
    for (let j = 0; j < J; j++) {
      const o = off + j * 3;
      _a.set(pose[o] + sx, pose[o + 1] + sy, pose[o + 2] + sz);
      _m.makeScale(radius, radius, radius).setPosition(_a);
      this.joints.setMatrixAt(this.nj, _m);
      this.joints.setColorAt(this.nj, colors[j]);
      this.jointId[this.nj] = id;
      this.jointIndex[this.nj] = j;
      this.nj++;
      const p = this.parents[j];
      if (p < 0) continue;
      const po = off + p * 3;
      _b.set(pose[po] + sx, pose[po + 1] + sy, pose[po + 2] + sz);
      _d.subVectors(_a, _b);
      const len = _d.length();
      if (len < 1e-6) _q.identity();
      else _q.setFromUnitVectors(Y_AXIS, _d.divideScalar(len));
      _s.set(radius, Math.max(len, 1e-6), radius);
      _m.compose(_a.add(_b).multiplyScalar(0.5), _q, _s);
      this.bones.setMatrixAt(this.nb, _m);
      this.bones.setColorAt(this.nb, colors[j]);
      this.boneId[this.nb] = id;
      this.nb++;
    }
  }

  end(): void {
    for (const [m, n] of [[this.bones, this.nb], [this.joints, this.nj]] as const) {
      m.count = n;
      // picking uses the bounds: recompute them from the new instances when next needed
      m.boundingSphere = null;
      m.boundingBox = null;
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

export interface ViewCallbacks {
  /** A sample was clicked (null: empty space). */
  select(k: number | null): void;
  /** The pose editor changed the pose; `begin` marks the start of a drag (for undo). */
  editPose(pose: Float32Array, begin: boolean): void;
  editActive(j: number | null): void;
}

interface Cell {
  x: number;
  y: number;
}

export class View {
  readonly renderer: THREE.WebGLRenderer;
  private scene = new THREE.Scene();
  private camera = new THREE.PerspectiveCamera(38, 1, 0.05, 200);
  private controls: OrbitControls;
  private world = new THREE.Group();
  private solidMat = new THREE.MeshStandardMaterial({ roughness: 0.55, metalness: 0.0 });
  private ghostMat = new THREE.MeshStandardMaterial({ roughness: 0.7, metalness: 0.0, transparent: true, opacity: 0.28, depthWrite: false });
  private editorMat = new THREE.MeshStandardMaterial({ roughness: 0.45, metalness: 0.0 });
  private main: SkeletonBatch | null = null;
  private ghosts: SkeletonBatch | null = null;
  private editor: SkeletonBatch | null = null;
  private sides: Side[] = [];
  private colors = { obs: [] as THREE.Color[], pred: [] as THREE.Color[], dim: [] as THREE.Color[], gt: [] as THREE.Color[], target: [] as THREE.Color[], editor: [] as THREE.Color[] };
  private manifestId = '';
  private light: THREE.DirectionalLight;
  private labels: HTMLDivElement[] = [];
  private labelLayer: HTMLDivElement;
  private raycaster = new THREE.Raycaster();
  private pointer = new THREE.Vector2();
  private down: { x: number; y: number; id: number } | null = null;
  private drag: { joint: number; plane: THREE.Plane } | null = null;
  private fitKey = '';
  private drawn: { cells: Cell[]; layout: string; rects: { x: number; y: number; w: number; h: number }[] } = { cells: [], layout: 'overlay', rects: [] };
  /** Direction (xy) along which the end poses stand: the camera's right when the layout was entered. */
  private endAxis: [number, number] = [1, 0];
  private resizeObs: ResizeObserver;
  private state: AppState | null = null;
  private lastSize = { w: 0, h: 0 };
  /** A software rasteriser (SwiftShader, llvmpipe) runs on the CPU: draw fewer frames, without shadows or MSAA. */
  readonly software: boolean;
  readonly rendererName: string;
  private dirty = true;
  private lastFrame = -1;
  private lastRender = 0;

  constructor(private container: HTMLElement, private cb: ViewCallbacks) {
    const gl = probeWebGl();
    this.software = gl.software;
    this.rendererName = gl.renderer;
    this.renderer = new THREE.WebGLRenderer({ antialias: !gl.software, powerPreference: 'high-performance' });
    this.renderer.setPixelRatio(gl.software ? 1 : Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.shadowMap.enabled = !gl.software;
    this.renderer.shadowMap.type = THREE.PCFShadowMap;
    this.renderer.domElement.dataset.testid = 'canvas';
    container.appendChild(this.renderer.domElement);
    this.labelLayer = document.createElement('div');
    this.labelLayer.className = 'labels';
    container.appendChild(this.labelLayer);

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

    this.scene.add(new THREE.HemisphereLight(0xffffff, 0xb0b4ba, 1.7));
    this.light = new THREE.DirectionalLight(0xffffff, 1.6);
    this.light.position.set(3, -4, 8);
    this.light.castShadow = true;
    this.light.shadow.mapSize.set(1024, 1024);
    const sc = this.light.shadow.camera;
    sc.left = -4; sc.right = 4; sc.top = 4; sc.bottom = -4; sc.near = 0.5; sc.far = 20;
    this.light.shadow.bias = -0.0005;
    this.scene.add(this.light, this.light.target);

    const floor = new THREE.Mesh(new THREE.PlaneGeometry(80, 80), new THREE.MeshStandardMaterial({ color: 0xe6e8eb, roughness: 1 }));
    floor.receiveShadow = true;
    floor.position.z = -0.001;
    this.scene.add(floor);
    const grid = new THREE.GridHelper(40, 80, 0xc5c9cf, 0xd7dade);
    grid.rotation.x = Math.PI / 2;
    (grid.material as THREE.Material).transparent = true;
    (grid.material as THREE.Material).opacity = 0.8;
    this.scene.add(grid);
    this.scene.add(this.world);

    const el = this.renderer.domElement;
    el.addEventListener('pointerdown', this.onDown);
    el.addEventListener('pointermove', this.onMove);
    el.addEventListener('pointerup', this.onUp);
    el.addEventListener('pointercancel', this.onUp);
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
    this.main?.dispose();
    this.ghosts?.dispose();
    this.editor?.dispose();
    this.manifestId = m.id;
    this.sides = m.joints.map(jointSide);
    const per = (pal: { left: number; right: number; centre: number }) => this.sides.map((s) => new THREE.Color(pal[s]));
    this.colors.obs = per(PALETTE.obs);
    this.colors.pred = per(PALETTE.pred);
    this.colors.dim = this.colors.pred.map((c) => c.clone().lerp(_bg, 0.62));
    this.colors.gt = this.sides.map(() => new THREE.Color(PALETTE.gt));
    this.colors.target = this.sides.map(() => new THREE.Color(PALETTE.target));
    this.colors.editor = per(PALETTE.editor);
    this.main = new SkeletonBatch(MAX_SAMPLES + 2, m.parents, this.solidMat);
    this.ghosts = new SkeletonBatch(2 * MAX_SAMPLES + 2, m.parents, this.ghostMat);
    this.editor = new SkeletonBatch(1, m.parents, this.editorMat, 2.1);
    for (const b of [this.main.bones, this.main.joints, this.editor.bones, this.editor.joints]) b.castShadow = true;
    this.main.addTo(this.world);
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
  private gridRects(K: number): { x: number; y: number; w: number; h: number }[] {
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

  /** Move the camera so the cells fit, keeping its viewing direction. */
  private fit(cells: Cell[], aspect = this.camera.aspect): void {
    const dir = _d.subVectors(this.camera.position, this.controls.target).normalize();
    if (!isFinite(dir.x) || dir.lengthSq() < 0.5) dir.set(0.5, -0.8, 0.3).normalize();
    const right = new THREE.Vector3().crossVectors(new THREE.Vector3(0, 0, 1), dir).normalize();
    let wr = 0.55, depth = 0;
    for (const c of cells) {
      wr = Math.max(wr, Math.abs(c.x * right.x + c.y * right.y) + 0.55);
      depth = Math.max(depth, Math.abs(c.x * dir.x + c.y * dir.y));
    }
    const tv = Math.tan(THREE.MathUtils.degToRad(this.camera.fov / 2));
    const dist = Math.max(1.05 / tv, wr / (tv * aspect)) * 1.08 + depth;
    this.controls.target.set(0, 0, 0.85);
    this.camera.position.copy(this.controls.target).addScaledVector(dir, dist);
    const sc = this.light.shadow.camera;
    const e = wr + depth + 1.5;
    sc.left = -e; sc.right = e; sc.top = e; sc.bottom = -e;
    sc.updateProjectionMatrix();
  }

  /** Draw the state at the playhead, when anything changed (state, frame, camera, size). */
  update(s: AppState): void {
    const moved = this.controls.update();
    const f = Math.floor(playhead.frame);
    if (moved || s !== this.state || f !== this.lastFrame) this.dirty = true;
    this.state = s;
    if (!this.dirty) return;
    const now = performance.now();
    if (this.software && now - this.lastRender < 100) return; // drawn on a later frame
    this.dirty = false;
    this.lastFrame = f;
    this.lastRender = now;
    this.draw(s, f);
  }

  private draw(s: AppState, f: number): void {
    const m = s.manifest, t = s.track;
    if (m) this.setupSkeleton(m);
    if (!m || !t || t.J !== m.joints.length || !this.main) {
      for (const b of [this.main, this.ghosts, this.editor]) { b?.begin(); b?.end(); }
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
    const key = `${m.id}|${layout}|${K}|${t.history.length}|${t.root.join(',')}`;
    const refit = key !== this.fitKey;
    if (refit && layout === 'end') {
      const dir = _d.subVectors(this.camera.position, this.controls.target);
      const r = new THREE.Vector3().crossVectors(new THREE.Vector3(0, 0, 1), dir).normalize();
      this.endAxis = isFinite(r.x) ? [r.x, r.y] : [1, 0];
    }
    const cells = grid ? [{ x: 0, y: 0 }] : this.cells(layout, sm ? K : 1);
    const rects = grid ? this.gridRects(K) : [];
    this.drawn = { cells, layout, rects };
    if (refit) {
      this.fitKey = key;
      this.fit(cells, grid ? rects[0].w / rects[0].h : this.camera.aspect);
    }
    const sel = s.selected !== null && sm && s.selected < K ? s.selected : null;
    if (grid) {
      const W = this.lastSize.w, H = this.lastSize.h;
      const aspect = this.camera.aspect;
      this.renderer.setScissorTest(true);
      rects.forEach((rc, k) => {
        this.fill(s, t, f, [{ x: 0, y: 0 }], 'grid', sel, k);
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
      this.fill(s, t, f, cells, layout, sel, null);
      this.renderer.render(this.scene, this.camera);
    }
    this.controls.enabled = !this.drag;
    this.drawLabels(s, t, cells, layout, rects);
  }

  /** The teaching view: the four branches of one traced sample side by side, at the playhead's frame of the window. */
  private drawTeach(s: AppState, t: Track, d: TeachData, f: number): void {
    const key = `${s.manifest!.id}|teach|${t.root.join(',')}`;
    const refit = key !== this.fitKey;
    if (refit) {
      const dir = _d.subVectors(this.camera.position, this.controls.target);
      const r = new THREE.Vector3().crossVectors(new THREE.Vector3(0, 0, 1), dir).normalize();
      this.endAxis = isFinite(r.x) ? [r.x, r.y] : [1, 0];
    }
    const [rx, ry] = this.endAxis;
    const sp = 1.2;
    const cells = BRANCHES.map((_, i) => ({ x: rx * (i - 1.5) * sp, y: ry * (i - 1.5) * sp }));
    this.drawn = { cells, layout: 'teach', rects: [] };
    // the teaching panel covers the right of the viewport: draw the skeletons left of it
    const W = this.lastSize.w, Hh = this.lastSize.h;
    const vw = W > 720 ? W - Math.min(350, Math.round(W * 0.42)) : W;
    const aspect = this.camera.aspect;
    // a virtual frame wider by the panel, of which the canvas shows the left part: the scene centre sits mid-way left of the panel
    const Fw = 2 * W - vw;
    this.camera.aspect = Fw / Hh;
    this.camera.setViewOffset(Fw, Hh, W - vw, 0, W, Hh);
    if (refit) {
      this.fitKey = key;
      this.fit(cells, vw / Hh);
    }
    const main = this.main!, ghosts = this.ghosts!, editor = this.editor!;
    main.begin();
    ghosts.begin();
    editor.begin();
    const poses = teachPoses(d, s.teach.step);
    const i = Math.max(0, Math.min(d.N - 1, f - (t.T - t.H)));
    const S = t.J * 3, r = 0.022;
    poses.forEach((p, b) => {
      main.add(p, i * S, i < d.H ? this.colors.obs : this.colors.pred, r, -2, cells[b].x, cells[b].y);
      if (d.mode === 'switch' && s.target) ghosts.add(s.target, 0, this.colors.target, r, -2, cells[b].x, cells[b].y);
    });
    main.end();
    ghosts.end();
    editor.end();
    this.renderer.render(this.scene, this.camera);
    this.controls.enabled = true;
    const w = W, h = Hh;
    cells.forEach((c, k) => {
      const el = this.label(k);
      el.className = 'label';
      el.style.width = el.style.height = '';
      el.textContent = `${k + 1} · ${BRANCHES[k].short}`;
      _a.set(t.root[0] + c.x, t.root[1] + c.y, t.floor + 1.95).add(this.world.position).project(this.camera);
      el.style.display = _a.z < 1 ? '' : 'none';
      el.style.transform = `translate(${((_a.x + 1) / 2) * w}px, ${((1 - _a.y) / 2) * h}px) translate(-50%, -100%)`;
    });
    this.hideLabels(cells.length);
    this.camera.clearViewOffset();
    this.camera.aspect = aspect;
    this.camera.updateProjectionMatrix();
  }

  /** Fill the batches with what one view shows; `only` limits it to one sample (grid cells). */
  private fill(s: AppState, t: Track, f: number, cells: Cell[], layout: string, sel: number | null, only: number | null): void {
    const main = this.main!, ghosts = this.ghosts!, editor = this.editor!;
    main.begin();
    ghosts.begin();
    editor.begin();
    const S = t.J * 3;
    const sm = t.samples;
    const r = 0.022;
    const off = t.T - t.H;
    const showTarget = !!s.target && (s.settings.mode === 'switch' || sm?.mode === 'switch');
    const ks = only !== null ? [only] : Array.from({ length: sm?.K ?? 0 }, (_, k) => k);
    const colsFor = (k: number) => (only !== null || sel === null || sel === k ? this.colors.pred : this.colors.dim);
    const radiusFor = (k: number) => (only !== null ? r : sel === k ? r * 1.25 : sel === null ? r : r * 0.8);
    const cellOf = (k: number) => cells[only !== null ? 0 : k] ?? cells[0];
    if (s.editor.open && s.editor.pose) {
      editor.add(s.editor.pose, 0, this.colors.editor.map((c, j) => (j === s.editor.active ? ACTIVE : c)), 0.026, -2);
      ghosts.add(t.history, (t.T - 1) * S, this.colors.gt, r * 0.8, -2);
    } else if (layout === 'end' && sm) {
      for (const k of ks) {
        const c = cellOf(k);
        main.add(sm.world, (k * t.N + t.N - 1) * S, colsFor(k), radiusFor(k), k, c.x, c.y);
        if (showTarget) ghosts.add(s.target!, 0, this.colors.target, r, -2, c.x, c.y);
        else if (s.showGt && t.gt && t.gtFrames === t.N - t.H) ghosts.add(t.gt, (t.gtFrames - 1) * S, this.colors.gt, r, -2, c.x, c.y);
      }
    } else if (!sm || f < t.T) {
      const i = Math.max(0, Math.min(t.T - 1, f));
      main.add(t.history, i * S, i < t.observed ? this.colors.obs : this.colors.pred, r, only ?? -1);
      if (showTarget) ghosts.add(s.target!, 0, this.colors.target, r, -2);
    } else {
      const i = Math.min(t.N - 1, f - off);
      for (const k of ks) {
        const c = cellOf(k);
        main.add(sm.world, (k * t.N + i) * S, colsFor(k), radiusFor(k), k, c.x, c.y);
      }
      if (s.showGt && t.gt && f - t.T < t.gtFrames) ghosts.add(t.gt, Math.max(0, f - t.T) * S, this.colors.gt, r, -2);
      if (showTarget) ghosts.add(s.target!, 0, this.colors.target, r, -2);
    }
    main.end();
    ghosts.end();
    editor.end();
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

  private drawLabels(s: AppState, t: Track, cells: Cell[], layout: string, rects: { x: number; y: number; w: number; h: number }[]): void {
    const sm = t.samples;
    if (!sm || layout === 'overlay' || s.editor.open) return this.hideLabels(0);
    const w = this.lastSize.w, h = this.lastSize.h;
    const n = rects.length || cells.length;
    for (let k = 0; k < n; k++) {
      const el = this.label(k);
      el.textContent = `#${k + 1}`;
      el.classList.toggle('selected', s.selected === k);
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

  private setPointer(e: PointerEvent): void {
    const rect = this.renderer.domElement.getBoundingClientRect();
    this.pointer.set(((e.clientX - rect.left) / rect.width) * 2 - 1, -((e.clientY - rect.top) / rect.height) * 2 + 1);
    this.raycaster.setFromCamera(this.pointer, this.camera);
  }

  private onDown = (e: PointerEvent): void => {
    this.down = { x: e.clientX, y: e.clientY, id: e.pointerId };
    const s = this.state;
    if (!s?.editor.open || !s.editor.pose || !this.editor || e.button !== 0) return;
    this.setPointer(e);
    const hits = this.raycaster.intersectObject(this.editor.joints, false);
    const hit = hits.find((h) => h.instanceId !== undefined && this.editor!.jointIndex[h.instanceId] > 0);
    if (!hit || hit.instanceId === undefined) return;
    const joint = this.editor.jointIndex[hit.instanceId];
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
    if (this.drawn.rects.length) {
      const rect = this.renderer.domElement.getBoundingClientRect();
      const x = e.clientX - rect.left, y = e.clientY - rect.top;
      const k = this.drawn.rects.findIndex((r) => x >= r.x && x < r.x + r.w && y >= r.y && y < r.y + r.h);
      return this.cb.select(k >= 0 && k !== this.state?.selected ? k : null);
    }
    this.setPointer(e);
    const hits = this.raycaster.intersectObjects([this.main.bones, this.main.joints], false);
    for (const h of hits) {
      if (h.instanceId === undefined) continue;
      const id = h.object === this.main.bones ? this.main.boneId[h.instanceId] : this.main.jointId[h.instanceId];
      if (id >= 0) return this.cb.select(id === this.state?.selected ? null : id);
    }
    this.cb.select(null);
  };

  /** Client (CSS pixel) position of a joint of the editor pose, or of the pose drawn at the playhead. */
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

  resetCamera(): void {
    this.camera.position.set(2.6, -4.2, 1.9);
    this.fitKey = '';
  }

  dispose(): void {
    this.resizeObs.disconnect();
    const el = this.renderer.domElement;
    el.removeEventListener('pointerdown', this.onDown);
    el.removeEventListener('pointermove', this.onMove);
    el.removeEventListener('pointerup', this.onUp);
    el.removeEventListener('pointercancel', this.onUp);
    this.main?.dispose();
    this.ghosts?.dispose();
    this.editor?.dispose();
    this.scene.traverse((o) => {
      const mesh = o as THREE.Mesh;
      if (mesh.geometry) mesh.geometry.dispose();
      const mat = mesh.material as THREE.Material | THREE.Material[] | undefined;
      if (Array.isArray(mat)) mat.forEach((x) => x.dispose());
      else mat?.dispose();
    });
    for (const mt of [this.solidMat, this.ghostMat, this.editorMat]) mt.dispose();
    this.controls.dispose();
    this.renderer.dispose();
    el.remove();
    this.labelLayer.remove();
  }
}
