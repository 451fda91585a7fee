/**
 * The three completion modes and the long horizon, measured on the app's
 * output: switch (does the motion reach a pose drawn in the editor?), part-body
 * control (do the chosen parts follow the reference?), continue (does the
 * timeline grow, seamlessly?), and the pose editor's invariants.
 */
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { after, before, test } from 'node:test';
import { E2E_MODEL, SHOTS, byTest, openReadyApp, setField, waitStatus } from './lib.mjs';

let app;
let page;

/** Mean error of the bones where held parts meet the predicted body (metres): 2.3 cm for the teacher (20 steps) and the 2-step student. */
const SEAM_LIMIT = 0.05;

/** Steps of the control test: 20, or the model's own default when the run names a model (run.mjs --model). */
let controlSteps = 20;

before(async () => {
  app = await openReadyApp();
  page = app.page;
  if (E2E_MODEL) {
    assert.equal(await page.evaluate(() => window.__humanmac.model.id), E2E_MODEL);
    controlSteps = Number(await page.locator(byTest('steps')).inputValue());
  }
});
after(async () => {
  await app?.close();
});

async function predict(timeout = 300_000) {
  await page.click(byTest('predict'));
  const s = await waitStatus(page, ['done', 'error'], timeout);
  assert.equal(s, 'done', await page.locator(byTest('predict-error')).textContent());
  return page.evaluate(() => window.__humanmac.lastPrediction);
}

/** Bone lengths of a pose [J][3]. */
const bones = (pose, parents) => parents.map((p, j) => (p < 0 ? 0 : Math.hypot(pose[j * 3] - pose[p * 3], pose[j * 3 + 1] - pose[p * 3 + 1], pose[j * 3 + 2] - pose[p * 3 + 2])));

/** Drag joint j of the editor pose by (dx, dy) pixels. */
async function dragJoint(j, dx, dy) {
  // the editor's panel and camera settle over a few frames after it opens: press where the joint
  // has stayed for two frames (a press on a stale position missed the joint once in a loaded CI run)
  let p = null;
  for (let tries = 0; tries < 40; tries++) {
    const a = await page.evaluate((j) => window.__humanmac.editorJointScreen(j), j);
    await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
    const b = await page.evaluate((j) => window.__humanmac.editorJointScreen(j), j);
    if (a && b && Math.hypot(a.x - b.x, a.y - b.y) < 0.5) { p = b; break; }
    await page.waitForTimeout(50);
  }
  assert.ok(p, 'editor joint on screen, and still');
  await page.mouse.move(p.x, p.y);
  await page.mouse.down();
  for (let i = 1; i <= 8; i++) await page.mouse.move(p.x + (dx * i) / 8, p.y + (dy * i) / 8);
  await page.mouse.up();
}

test('pose editor: dragging keeps bone lengths; mirror and undo', async () => {
  // the editor button lives in the switch options
  await setField(page, 'mode', 'switch');
  await page.click(byTest('edit-target'));
  await page.waitForSelector(`${byTest('pose-editor')}:not([hidden])`);
  await page.click(byTest('editor-from-rest'));
  const m = await page.evaluate(() => window.__humanmac.model);
  const j = (name) => m.joints.indexOf(name);
  const p0 = await page.evaluate(() => window.__humanmac.editorPose);
  // raise the right arm sideways and bend the left elbow
  await dragJoint(j('RElbow'), -60, -110);
  await dragJoint(j('LWrist'), 50, -70);
  const p1 = await page.evaluate(() => window.__humanmac.editorPose);
  const b0 = bones(p0, m.parents), b1 = bones(p1, m.parents);
  const maxBoneChange = Math.max(...b0.map((b, i) => Math.abs(b - b1[i])));
  const moved = Math.hypot(...[0, 1, 2].map((d) => p1[j('RWrist') * 3 + d] - p0[j('RWrist') * 3 + d]));
  console.log(`  editor: right wrist moved ${(moved * 100).toFixed(1)} cm by dragging the elbow; largest bone-length change ${(maxBoneChange * 1000).toFixed(3)} mm`);
  assert.ok(moved > 0.1, 'the drag moved the arm');
  assert.ok(maxBoneChange < 1e-4, 'bone lengths kept');
  await page.click(byTest('editor-mirror'));
  const pm = await page.evaluate(() => window.__humanmac.editorPose);
  // the mirrored pose raises the left arm instead: its left elbow is where the right one was, reflected
  const hmDiff = Math.abs(pm[j('LElbow') * 3 + 2] - p1[j('RElbow') * 3 + 2]);
  console.log(`  mirror: left elbow height ${pm[j('LElbow') * 3 + 2].toFixed(3)} vs right elbow before ${p1[j('RElbow') * 3 + 2].toFixed(3)}`);
  assert.ok(hmDiff < 1e-3);
  await page.click(byTest('editor-undo'));
  const pu = await page.evaluate(() => window.__humanmac.editorPose);
  assert.deepEqual(Array.from(pu), Array.from(p1), 'undo restores the pose before mirroring');
  await page.screenshot({ path: join(SHOTS, 'pose-editor.png') });
  await page.click(byTest('editor-done'));
  await page.waitForSelector(`${byTest('pose-editor')}[hidden]`, { state: 'attached' });
  assert.equal(await page.locator(byTest('mode')).inputValue(), 'switch');
});

test('switch: the end frames reach the drawn target pose', async () => {
  const M = Number(await page.locator(byTest('switch-frames')).inputValue());
  await setField(page, 'samples', 10);
  const steps = Number(await page.locator(byTest('steps')).inputValue());
  const last = await predict();
  assert.equal(last.mode, 'switch');
  const r = await page.evaluate((M) => {
    const h = window.__humanmac;
    const { J, N } = h.model;
    const target = h.switchTarget.pose; // world [J][3], root at the track root
    const err = h.samples.map((s) => {
      let sum = 0, lastSum = 0;
      for (let f = N - M; f < N; f++) {
        for (let j = 1; j < J; j++) {
          const o = (f * J + j) * 3;
          // both are root-relative (samples hold their root at the track root, as the target does)
          const d = Math.hypot(...[0, 1, 2].map((k) => (s[o + k] - s[f * J * 3 + k]) - (target[j * 3 + k] - target[k])));
          sum += d;
          if (f === N - 1) lastSum += d;
        }
      }
      return { mean: sum / (M * (J - 1)), last: lastSum / (J - 1) };
    });
    // how far the target is from the observation: the size of the task
    const obs = h.observation;
    let far = 0;
    for (let j = 1; j < J; j++) far += Math.hypot(...[0, 1, 2].map((k) => (obs[((h.model.H - 1) * J + j) * 3 + k] - obs[((h.model.H - 1) * J) * 3 + k]) - (target[j * 3 + k] - target[k])));
    return { err, far: far / (J - 1), frames: h.switchTarget.frames.length / h.model.C };
  }, M);
  const means = r.err.map((e) => e.mean);
  const avg = means.reduce((a, b) => a + b, 0) / means.length;
  await page.click(`${byTest('layout')} button[data-layout="end"]`);
  await page.waitForTimeout(300);
  await page.screenshot({ path: join(SHOTS, 'switch-end-poses.png') });
  await page.click(`${byTest('layout')} button[data-layout="overlay"]`);
  console.log(`  switch (K=${r.err.length}, ${steps} steps, last ${M} frames hold the target; target ${(r.far * 100).toFixed(1)} cm per joint from the last observed pose):`);
  console.log(`    mean per-joint distance over the held frames: ${(avg * 100).toFixed(2)} cm (samples: ${means.map((v) => (v * 100).toFixed(1)).join(', ')} cm); at the last frame ${(r.err.reduce((a, e) => a + e.last, 0) / r.err.length * 100).toFixed(2)} cm`);
  assert.equal(r.frames, M);
  assert.ok(avg < 0.05, `switch misses the target by ${(avg * 100).toFixed(2)} cm per joint on average (limit 5 cm)`);
});

test('control: the chosen parts follow the reference (a sample), the rest is predicted', async () => {
  await setField(page, 'mode', 'predict');
  await setField(page, 'samples', 6);
  await setField(page, 'steps', controlSteps);
  await predict();
  await setField(page, 'mode', 'control');
  await page.check(byTest('parts-left_arm'));
  await page.check(byTest('parts-right_leg'));
  await setField(page, 'control-reference', '2');
  const last = await predict();
  assert.deepEqual(last.parts, ['right_leg', 'left_arm']);
  const r = await page.evaluate(() => {
    const h = window.__humanmac;
    const { H, N, C, groups } = h.model;
    const ref = h.reference;
    const parts = h.controlledParts;
    const held = parts.flatMap((p) => groups[p]);
    const free = Array.from({ length: C / 3 }, (_, j) => j).filter((j) => !held.includes(j));
    const dist = (s, js, from, to) => {
      let sum = 0, max = 0;
      for (let f = from; f < to; f++) for (const j of js) {
        const d = Math.hypot(s[f * C + 3 * j] - ref[f * C + 3 * j], s[f * C + 3 * j + 1] - ref[f * C + 3 * j + 1], s[f * C + 3 * j + 2] - ref[f * C + 3 * j + 2]);
        sum += d;
        max = Math.max(max, d);
      }
      return { mean: sum / ((to - from) * js.length), max };
    };
    const s = h.samplesModel;
    // where a held part meets the predicted body: each held joint whose parent is free, the bone between them,
    // against its length in the observation (the rigid end keeps the held joint and places the rest from it)
    // (full joint jj is model channel group jj - 1; the root sits at the origin in model space)
    const { parents, J } = h.model;
    const seams = held.map((j) => j + 1).filter((jj) => !held.includes(parents[jj] - 1));
    const at = (x, f, jj) => (jj === 0 ? [0, 0, 0] : [0, 1, 2].map((d) => x[f * C + 3 * (jj - 1) + d]));
    const len = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    const obs = h.observation;                                           // world [H][J][3]
    const wAt = (f, jj) => [0, 1, 2].map((d) => obs[(f * J + jj) * 3 + d]);
    const l0 = seams.map((jj) => { let l = 0; for (let g = 0; g < H; g++) l += len(wAt(g, jj), wAt(g, parents[jj])) / H; return l; });
    const seam = s.map((x) => {
      let sum = 0;
      for (let f = H; f < N; f++) seams.forEach((jj, i) => { sum += Math.abs(len(at(x, f, jj), at(x, f, parents[jj])) - l0[i]); });
      return sum / ((N - H) * seams.length);
    });
    return {
      parts,
      held: s.map((x) => dist(x, held, H, N)),
      free: s.map((x) => dist(x, free, H, N)),
      seam,
    };
  });
  const heldMean = r.held.reduce((a, x) => a + x.mean, 0) / r.held.length;
  const heldMax = Math.max(...r.held.map((x) => x.max));
  const freeMean = r.free.reduce((a, x) => a + x.mean, 0) / r.free.length;
  const seamMean = r.seam.reduce((a, x) => a + x, 0) / r.seam.length;
  console.log(`  control (${r.parts.join(' + ')} follow sample #3; K=${r.held.length}, ${controlSteps} steps): controlled joints ${(heldMean * 100).toFixed(4)} cm from the reference on average (max ${(heldMax * 100).toFixed(4)} cm); free joints ${(freeMean * 100).toFixed(1)} cm (predicted anew); the bones where held parts meet the body ${(seamMean * 100).toFixed(2)} cm off their length`);
  // the held parts are the reference itself (src/predict.ts holdParts), to float32 rounding
  assert.ok(heldMax < 1e-5, `controlled parts drift ${(heldMax * 100).toFixed(4)} cm`);
  assert.ok(freeMean > 0.01, 'the rest is predicted, not copied');
  assert.ok(seamMean < SEAM_LIMIT, `the held parts meet the body ${(seamMean * 100).toFixed(2)} cm off the bone length (limit ${SEAM_LIMIT * 100} cm)`);
});

test('continue: a chosen sample is extended by another prediction, the timeline grows', async () => {
  await setField(page, 'mode', 'predict');
  await setField(page, 'samples', 5);
  await setField(page, 'steps', 20);
  await predict();
  const before = await page.evaluate(() => window.__humanmac.track);
  // highlight a sample by clicking it: in the end-pose layout each sample has its own place
  await page.click(`${byTest('layout')} button[data-layout="end"]`);
  await page.waitForTimeout(300);
  const pos = await page.evaluate(() => window.__humanmac.sampleScreen(2));
  await page.mouse.click(pos.x, pos.y);
  const picked = await page.evaluate(() => window.__humanmac.selected);
  await page.screenshot({ path: join(SHOTS, 'end-poses-selected.png') });
  await page.click(`${byTest('layout')} button[data-layout="overlay"]`);
  assert.equal(picked, 2, 'clicking sample #3 highlights it');
  const chosen = await page.evaluate(() => window.__humanmac.samples[2]);
  for (let round = 1; round <= 2; round++) {
    await page.click(byTest('continue'));
    const s = await waitStatus(page, ['done', 'error'], 300_000);
    assert.equal(s, 'done');
  }
  const r = await page.evaluate(() => ({ track: window.__humanmac.track, history: window.__humanmac.history, max: Number(document.querySelector('[data-testid="timeline"]').max) }));
  const F = before.N - before.H;
  // the history now holds the chosen sample's predicted frames right after the observation
  const S = chosen.length / before.N;
  let diff = 0;
  for (let i = before.H * S; i < before.N * S; i++) diff = Math.max(diff, Math.abs(r.history[i] - chosen[i]));
  console.log(`  continue: clicked sample #${picked + 1}; timeline ${before.timeline} -> ${r.track.timeline} frames after 2 continuations (history ${before.T} -> ${r.track.T}); history = chosen sample to ${diff.toExponential(1)} m`);
  assert.ok(diff < 1e-6);
  assert.equal(r.track.T, before.T + 2 * F);
  assert.equal(r.track.timeline, before.timeline + 2 * F);
  assert.equal(r.max, r.track.timeline - 1);
  assert.equal(r.track.continued, 2);
  assert.ok(chosen.length > 0);
});
