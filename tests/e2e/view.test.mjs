/**
 * The 3D view and the panel's layout, in a real Chromium against the build:
 * what is visible without scrolling at 1280x800 and at a phone's 390x844, the
 * Advanced group, the teaching view's labels, a colour per sample and its
 * emphasis, picking by click, the floor grid and contact shadows, the camera
 * presets, the pose editor's first view, the grid layout's cells, and drawing
 * on demand (nothing drawn while idle, playback not drawn while sampling).
 */
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { after, test } from 'node:test';
import { SHOTS, byTest, openReadyApp, setField, waitStatus } from './lib.mjs';

const SIZES = [{ name: 'desktop', width: 1280, height: 800 }, { name: 'phone', width: 390, height: 844 }];
const apps = [];
after(async () => {
  for (const a of apps) await a.close();
});

async function open(viewport) {
  const app = await openReadyApp({ viewport });
  apps.push(app);
  return app;
}

/** Bounding boxes (client pixels) of elements by test id, and the panel's scroll position. */
const boxes = (page, ids) => page.evaluate((ids) => {
  const out = {};
  for (const id of ids) {
    const e = document.querySelector(`[data-testid="${id}"]`);
    const r = e.getBoundingClientRect();
    out[id] = { x: r.x, y: r.y, w: r.width, h: r.height, bottom: r.bottom, right: r.right, shown: !e.hidden && r.width > 0 && r.height > 0 };
  }
  return { boxes: out, scroll: document.querySelector('.panel').scrollTop, vw: innerWidth, vh: innerHeight };
}, ids);

const inViewport = (b, vw, vh) => b.shown && b.x >= 0 && b.y >= 0 && b.right <= vw + 0.5 && b.bottom <= vh + 0.5;

/** Pause playback (Space on the page, not in a field). */
async function pause(page) {
  await page.evaluate(() => document.activeElement instanceof HTMLElement && document.activeElement.blur());
  if (await page.evaluate(() => window.__humanmac.playhead.playing)) await page.keyboard.press('Space');
  assert.equal(await page.evaluate(() => window.__humanmac.playhead.playing), false);
}

/** Wait until the view has drawn frame `f` (or any frame when f is undefined) in `layout`. */
const drawnAt = (page, f, layout) => page.waitForFunction(([f, layout]) => {
  const d = window.__humanmac.drawn();
  return d && (f === null || d.frame === f) && (!layout || d.layout === layout) ? d : null;
}, [f ?? null, layout ?? null], { timeout: 10_000, polling: 50 }).then((h) => h.jsonValue());

/** Go to timeline frame f (paused) and wait until it is drawn. */
async function seek(page, f, layout) {
  await page.locator(byTest('timeline')).fill(String(f));
  return drawnAt(page, f, layout);
}

/** Pixels of the page screenshot at client points: [r, g, b] each (decoded in the page). */
async function pixels(page, points) {
  const png = await page.screenshot();
  return page.evaluate(async ([b64, pts]) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = new OffscreenCanvas(img.width, img.height);
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    return pts.map(({ x, y }) => Array.from(g.getImageData(Math.round(x), Math.round(y), 1, 1).data.slice(0, 3)));
  }, [png.toString('base64'), points]);
}

const rgb = (hex) => [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16));
const dist3 = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
const lum = (p) => 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
const lightness = (p) => (Math.max(...p) + Math.min(...p)) / 510;
/** Chromaticity: the colour without its brightness (lighting scales all three channels). */
const chroma = (p) => {
  const s = p[0] + p[1] + p[2] || 1;
  return [p[0] / s, p[1] / s];
};

function segDist(p, a, b) {
  const vx = b.x - a.x, vy = b.y - a.y, l2 = vx * vx + vy * vy;
  const t = l2 ? Math.max(0, Math.min(1, ((p.x - a.x) * vx + (p.y - a.y) * vy) / l2)) : 0;
  return Math.hypot(p.x - a.x - t * vx, p.y - a.y - t * vy);
}
/** Distance (px) from a point to the nearest bone of a drawn skeleton. */
const boneDist = (p, sk, parents) => Math.min(...sk.joints.map((q, j) => segDist(p, q, parents[j] >= 0 ? sk.joints[parents[j]] : q)));

function segmentsCross(a, b, c, d) {
  const o = (p, q, r) => Math.sign((q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x));
  return o(a, b, c) !== o(a, b, d) && o(c, d, a) !== o(c, d, b);
}

for (const size of SIZES) {
  test(`layout at ${size.width}x${size.height}: Predict, the progress and the results without scrolling; Advanced folded; teaching labels apart`, async () => {
    const { page, errors } = await open({ width: size.width, height: size.height });
    const vw = size.width, vh = size.height;
    // the jargon controls sit in a folded Advanced group, one plain sentence each
    const adv = await page.evaluate(() => {
      const d = document.querySelector('[data-testid="advanced"]');
      return {
        tag: d.tagName, open: d.open, summary: d.querySelector('summary').textContent.trim(),
        controls: ['steps', 'sampler', 'grid', 'seed'].map((id) => {
          const el = document.querySelector(`[data-testid="${id}"]`);
          const hint = el.closest('label')?.querySelector('.hint')?.textContent ?? '';
          return { id, inside: d.contains(el), hint };
        }),
      };
    });
    console.log(`  ${size.name}: Advanced "${adv.summary}"; ${adv.controls.map((c) => `${c.id}: "${c.hint}"`).join(' ')}`);
    assert.equal(adv.tag, 'DETAILS');
    assert.equal(adv.open, false);
    for (const c of adv.controls) {
      assert.ok(c.inside, `${c.id} is in the Advanced group`);
      assert.match(c.hint, /^[A-Z][^.]{15,140}\.$/, `${c.id}: one plain sentence`);
    }
    // a slow prediction, so that its progress can be measured on screen (the group is folded again)
    await setField(page, 'steps', 100);
    await page.evaluate(() => { document.querySelector('[data-testid="advanced"]').open = false; document.querySelector('.panel').scrollTop = 0; });
    const ids = ['predict', 'cancel', 'progress', 'metrics', 'share', 'export-json', 'export-bvh', 'export-video', 'layout'];
    await page.waitForFunction(() => !document.querySelector('[data-testid="predict"]').disabled);
    await page.locator(byTest('predict')).dispatchEvent('click');
    await waitStatus(page, 'sampling', 10_000);
    await page.waitForFunction(() => /step [1-9]/.test(document.querySelector('[data-testid="progress"]').textContent), null, { timeout: 60_000 });
    const during = await boxes(page, ids);
    await waitStatus(page, 'done', 300_000);
    await page.evaluate(() => { document.querySelector('.panel').scrollTop = 0; });
    const done = await boxes(page, ids);
    const fmt = (b) => `${Math.round(b.x)},${Math.round(b.y)} ${Math.round(b.w)}x${Math.round(b.h)}`;
    console.log(`  ${size.name}: predict ${fmt(done.boxes.predict)}, progress (sampling) ${fmt(during.boxes.progress)}, metrics ${fmt(done.boxes.metrics)}, share ${fmt(done.boxes.share)}, video ${fmt(done.boxes['export-video'])}; panel scrollTop ${done.scroll}`);
    assert.equal(done.scroll, 0);
    assert.ok(inViewport(during.boxes.progress, vw, vh), `progress visible while sampling: ${JSON.stringify(during.boxes.progress)}`);
    assert.ok(inViewport(during.boxes.cancel, vw, vh), 'Cancel visible while sampling');
    for (const id of ['predict', 'metrics', 'share', 'export-json', 'export-bvh', 'export-video', 'layout']) {
      assert.ok(inViewport(done.boxes[id], vw, vh), `${id} visible without scrolling: ${JSON.stringify(done.boxes[id])}`);
    }
    // the 3D view keeps a usable size
    const canvas = await page.locator(byTest('canvas')).boundingBox();
    assert.ok(canvas.width >= Math.min(vw, 900) * 0.7 && canvas.height >= vh * 0.35, `canvas ${canvas.width}x${canvas.height}`);
    if (size.name === 'phone') {
      // the main actions come before the settings that a visitor rarely changes
      const order = await page.evaluate(() => Object.fromEntries(['sec-predict', 'sec-run', 'sec-results', 'sec-obs', 'sec-model'].map((id) => [id, document.getElementById(id).getBoundingClientRect().top])));
      console.log(`  phone: panel order (top, px): ${Object.entries(order).map(([k, v]) => `${k} ${Math.round(v)}`).join(', ')}`);
      assert.ok(order['sec-results'] < order['sec-obs'] && order['sec-results'] < order['sec-model'], 'results before observation and model settings');
      // scrolled to the bottom of the panel, Predict is still on screen (pinned)
      await page.evaluate(() => { const p = document.querySelector('.panel'); p.scrollTop = p.scrollHeight; });
      const scrolled = await boxes(page, ['predict']);
      assert.ok(scrolled.scroll > 0, 'the panel scrolls');
      assert.ok(inViewport(scrolled.boxes.predict, vw, vh), `Predict pinned while scrolled: ${JSON.stringify(scrolled.boxes.predict)}`);
      await page.evaluate(() => { document.querySelector('.panel').scrollTop = 0; });
    }
    await page.screenshot({ path: join(SHOTS, `layout-${size.name}.png`) });

    // the teaching view: four labels over the skeletons, none overlapping another or the panel, none cut
    await setField(page, 'steps', 8);
    await page.locator(byTest('teach')).dispatchEvent('click');
    await page.waitForFunction(() => window.__humanmac.teach.steps > 0 && !window.__humanmac.teach.busy, null, { timeout: 120_000 });
    await page.waitForFunction(() => document.querySelectorAll('.label.teach-label').length === 4 && [...document.querySelectorAll('.label.teach-label')].every((e) => e.style.display !== 'none'), null, { timeout: 10_000 });
    const lab = await page.evaluate(() => {
      const r = (e) => { const b = e.getBoundingClientRect(); return { x: b.x, y: b.y, right: b.right, bottom: b.bottom, w: b.width, h: b.height }; };
      return {
        labels: [...document.querySelectorAll('.label.teach-label')].map((e) => ({ text: e.textContent, ...r(e), cut: e.scrollWidth > e.clientWidth + 1 || e.scrollHeight > e.clientHeight + 1 })),
        panel: r(document.querySelector('[data-testid="teach-panel"]')),
        canvas: r(document.querySelector('[data-testid="canvas"]')),
      };
    });
    console.log(`  ${size.name}: teaching labels ${lab.labels.map((l) => `"${l.text}" ${Math.round(l.x)}-${Math.round(l.right)}`).join(', ')}; panel from x ${Math.round(lab.panel.x)}, y ${Math.round(lab.panel.y)}`);
    await page.screenshot({ path: join(SHOTS, `teach-labels-${size.name}.png`) });
    const overlap = (a, b) => a.x < b.right - 0.5 && b.x < a.right - 0.5 && a.y < b.bottom - 0.5 && b.y < a.bottom - 0.5;
    lab.labels.forEach((a, i) => {
      assert.ok(!a.cut, `label "${a.text}" is cut`);
      assert.ok(a.x >= lab.canvas.x - 0.5 && a.right <= lab.canvas.right + 0.5 && a.y >= lab.canvas.y - 0.5, `label "${a.text}" inside the view`);
      assert.ok(!overlap(a, lab.panel), `label "${a.text}" under the teaching panel`);
      lab.labels.slice(i + 1).forEach((b) => assert.ok(!overlap(a, b), `labels "${a.text}" and "${b.text}" overlap`));
    });
    // each label stands over its own skeleton: left to right in the branches' order
    assert.deepEqual(lab.labels.map((l) => l.text.slice(0, 1)), ['1', '2', '3', '4']);
    assert.ok(lab.labels.every((l, i) => i === 0 || l.x > lab.labels[i - 1].x));
    await page.locator(byTest('teach-close')).dispatchEvent('click');
    assert.deepEqual(errors, []);
  });
}

test('samples: a colour each, the highlighted one emphasised, a click picks the sample under it', async () => {
  const { page, errors } = await open({ width: 1280, height: 800 });
  await page.click(byTest('predict'));
  await waitStatus(page, 'done', 300_000);
  await pause(page);
  const model = await page.evaluate(() => window.__humanmac.model);
  const K = await page.evaluate(() => window.__humanmac.samples.length);
  // a frame in the middle of the prediction, overlay layout
  const T = await page.evaluate(() => window.__humanmac.track.T);
  const f = T + 40;
  let d = await seek(page, f, 'overlay');
  const samples = d.skeletons.filter((s) => s.kind === 'sample');
  assert.equal(samples.length, K);
  const colours = samples.map((s) => rgb(s.color));
  let minPair = Infinity;
  colours.forEach((a, i) => colours.slice(i + 1).forEach((b) => { minPair = Math.min(minPair, dist3(a, b)); }));
  const sides = samples.map((s) => ({ l: lightness(rgb(s.sides.left)), r: lightness(rgb(s.sides.right)) }));
  console.log(`  ${K} sample colours ${samples.map((s) => s.color).join(' ')}; closest pair ${minPair.toFixed(0)} apart (RGB); left/right lightness ${sides.map((x) => `${x.l.toFixed(2)}/${x.r.toFixed(2)}`).join(' ')}`);
  assert.equal(new Set(samples.map((s) => s.color)).size, K, 'distinct colours');
  assert.ok(minPair >= 60, `colours too close: ${minPair}`);
  for (const x of sides) assert.ok(x.l - x.r >= 0.2, `left lighter than right: ${JSON.stringify(x)}`);

  // points where one sample is drawn and no other comes within 12 px: its joints far from every other sample's bones
  const pickPoint = (dd, k) => {
    const me = dd.skeletons.find((s) => s.kind === 'sample' && s.id === k);
    const others = dd.skeletons.filter((s) => s.kind === 'sample' && s.id !== k);
    let best = null;
    for (const p of me.joints) {
      const clear = Math.min(...others.map((o) => boneDist(p, o, model.parents)));
      if (!best || clear > best.clear) best = { x: p.x, y: p.y, clear };
    }
    return best;
  };
  const points = samples.map((s) => ({ k: s.id, ...pickPoint(d, s.id) })).filter((p) => p.clear >= 12);
  console.log(`  isolated pick points for ${points.length} of ${K} samples (clearance ${points.map((p) => p.clear.toFixed(0)).join(', ')} px)`);
  assert.ok(points.length >= Math.min(4, K), 'enough samples to test picking');
  // the pixel there has the sample's colour (hue), closer to it than to any other sample's
  const px = await pixels(page, points);
  let hueOk = 0;
  points.forEach((p, i) => {
    const c = chroma(px[i]);
    const near = samples.map((s) => ({ id: s.id, d: Math.min(...[s.color, s.sides.left, s.sides.right].map((h) => Math.hypot(...chroma(rgb(h)).map((v, n) => v - c[n])))) })).sort((a, b) => a.d - b.d)[0];
    if (near.id === p.k) hueOk++;
  });
  console.log(`  the pixel at the pick point has that sample's colour for ${hueOk} of ${points.length}`);
  assert.ok(hueOk >= Math.ceil(points.length * 0.75), 'the drawn colours are the samples\' colours');
  // click each: that sample is highlighted (and a second click clears it)
  let hits = 0;
  for (const p of points) {
    await page.mouse.click(p.x, p.y);
    await page.waitForFunction(() => window.__humanmac.selected !== undefined);
    const sel = await page.evaluate(() => window.__humanmac.selected);
    if (sel === p.k) hits++;
    else console.log(`  click at ${p.x.toFixed(0)},${p.y.toFixed(0)} aimed at #${p.k + 1} picked ${sel === null ? 'nothing' : `#${sel + 1}`}`);
    if (sel !== null) {
      await page.mouse.click(p.x, p.y);
      await page.waitForFunction(() => window.__humanmac.selected === null, null, { timeout: 5000 });
    }
  }
  console.log(`  clicks: ${hits} of ${points.length} picked the sample aimed at`);
  assert.equal(hits, points.length);
  // a click on empty floor picks nothing
  const box = await page.locator(byTest('canvas')).boundingBox();
  await page.mouse.click(box.x + 30, box.y + box.height - 60);
  assert.equal(await page.evaluate(() => window.__humanmac.selected), null);

  // highlighted: the others dimmed (their pixels move toward the background), the chosen one drawn as before or stronger
  const [a, b] = points;
  const before = await pixels(page, [a, b]);
  await page.mouse.click(a.x, a.y);
  await page.waitForFunction((k) => window.__humanmac.drawn().selected === k, a.k);
  d = await drawnAt(page, f);
  const after = await pixels(page, [a, b]);
  const bg = [243, 244, 246];
  const styles = d.skeletons.filter((s) => s.kind === 'sample').map((s) => s.style);
  console.log(`  #${a.k + 1} highlighted: its pixel ${before[0]} -> ${after[0]}; #${b.k + 1}'s ${before[1]} -> ${after[1]} (background ${bg}); styles ${styles.join(' ')}`);
  assert.equal(styles.filter((s) => s === 'highlighted').length, 1);
  assert.equal(styles.filter((s) => s === 'dimmed').length, K - 1);
  assert.ok(dist3(after[1], bg) < dist3(before[1], bg) - 15, 'another sample is dimmed');
  assert.ok(dist3(after[0], bg) >= dist3(before[0], bg) - 10, 'the highlighted sample is not dimmed');
  await page.screenshot({ path: join(SHOTS, 'highlighted.png') });
  await page.mouse.click(a.x, a.y);
  assert.deepEqual(errors, []);
});

test('floor grid and contact shadows; camera presets and their keys; the hint', async () => {
  const { page, errors } = await open({ width: 1280, height: 800 });
  await pause(page);
  // the rest pose: both feet on the floor
  await setField(page, 'source', 'rest');
  await page.waitForFunction(() => /Rest pose/.test(document.querySelector('[data-testid="obs-info"]').textContent));
  await page.click(byTest('camera-top'));
  await page.waitForFunction(() => window.__humanmac.camera()?.preset === 'top');
  await page.waitForTimeout(400);
  await drawnAt(page);
  const m = await page.evaluate(() => window.__humanmac.model);
  const t = await page.evaluate(() => window.__humanmac.track);
  const hist = await page.evaluate(() => window.__humanmac.history);
  const S = m.J * 3, last = (t.T - 1) * S;
  const feet = m.joints.map((n, j) => (/foot|toe|ankle/i.test(n) ? j : -1)).filter((j) => j >= 0);
  // the rest pose is on screen: the drawn foot is where the rest pose's foot projects
  await page.waitForFunction(([j, p]) => {
    const d = window.__humanmac.drawn();
    const sk = d?.skeletons.find((x) => x.kind === 'history');
    const q = window.__humanmac.project(p);
    return sk && q && Math.hypot(sk.joints[j].x - q.x, sk.joints[j].y - q.y) < 1.5;
  }, [feet[0], [hist[last + feet[0] * 3], hist[last + feet[0] * 3 + 1], hist[last + feet[0] * 3 + 2]]], { timeout: 10_000, polling: 50 });
  await page.waitForTimeout(300);
  const floorZ = Math.min(...feet.map((j) => hist[last + j * 3 + 2]));
  // beside each foot (outside its joint's sphere, inside its shadow) and a floor point away from the figure and the grid lines
  // (in front of and behind each foot; the lighter of the two, as the leg above may hide one)
  const near = [], far = [];
  for (const j of feet) {
    const [x, y] = [hist[last + j * 3], hist[last + j * 3 + 1]];
    for (const dy of [0.055, -0.055]) near.push(await page.evaluate((p) => window.__humanmac.project(p), [x, y + dy, floorZ]));
  }
  for (const [dx, dy] of [[0.75, 0.25], [-0.75, 0.25], [0.25, -0.75]]) far.push(await page.evaluate((p) => window.__humanmac.project(p), [t.root[0] + dx, t.root[1] + dy, floorZ]));
  const pn = await pixels(page, near), pf = await pixels(page, far);
  const floorLum = Math.min(...pf.map(lum));
  const beside = feet.map((_, i) => Math.max(lum(pn[2 * i]), lum(pn[2 * i + 1])));
  console.log(`  floor luminance ${pf.map((p) => lum(p).toFixed(0)).join('/')}; beside the feet (shadow) ${pn.map((p) => lum(p).toFixed(0)).join('/')}`);
  for (const v of beside) assert.ok(v < floorLum - 8, `a contact shadow beside each foot (${v.toFixed(0)} vs floor ${floorLum.toFixed(0)})`);
  // the grid: a line every 0.5 m relative to the root (darker than the floor between lines)
  const line = [];
  for (let i = 0; i <= 20; i++) line.push(await page.evaluate((p) => window.__humanmac.project(p), [t.root[0] + 0.9 + i * 0.01, t.root[1] + 0.35, floorZ]));
  const pl = (await pixels(page, line)).map(lum);
  console.log(`  across the grid line at +1.0 m: luminance ${pl.map((v) => v.toFixed(0)).join(' ')}`);
  assert.ok(Math.min(...pl.slice(8, 13)) < Math.max(pl[0], pl[20]) - 10, 'a grid line at 1.0 m');
  await page.screenshot({ path: join(SHOTS, 'shadows-top.png') });

  // presets: front (the figure faces the camera: its left on the viewer's right), side (left and right overlap), top (height collapses)
  const measure = async () => {
    const d = await drawnAt(page);
    const sk = d.skeletons.find((s) => s.kind === 'history' || s.kind === 'sample');
    const side = (re) => m.joints.map((n, j) => (re.test(n) ? j : -1)).filter((j) => j >= 0);
    const L = side(/^L/), R = side(/^R/);
    const mx = (js) => js.reduce((a, j) => a + sk.joints[j].x, 0) / js.length;
    const ys = sk.joints.map((p) => p.y);
    return { lr: mx(L) - mx(R), height: Math.max(...ys) - Math.min(...ys) };
  };
  const res = {};
  for (const v of ['front', 'side', 'top', 'reset']) {
    await page.click(byTest(`camera-${v}`));
    await page.waitForFunction((v) => window.__humanmac.camera()?.preset === v, v);
    await page.waitForTimeout(500); // damping settles
    res[v] = { ...(await measure()), cam: await page.evaluate(() => window.__humanmac.camera()) };
    await page.locator('#viewport').screenshot({ path: join(SHOTS, `camera-${v}.png`) });
  }
  console.log(`  presets (left minus right mean x, figure height, px): ${Object.entries(res).map(([k, r]) => `${k} ${r.lr.toFixed(0)} / ${r.height.toFixed(0)} (camera dir ${r.cam.dir.map((x) => x.toFixed(2)).join(',')})`).join('; ')}`);
  assert.ok(res.front.lr > 25, 'front: the figure\'s left is on the viewer\'s right');
  assert.ok(Math.abs(res.side.lr) < res.front.lr * 0.35, 'side: left and right nearly in line');
  assert.ok(res.top.height < res.front.height * 0.5, 'top: the figure seen from above');
  assert.ok(res.top.cam.dir[2] > 0.95 && res.front.cam.dir[2] < 0.3 && res.side.cam.dir[2] < 0.3);
  assert.ok(Math.abs(res.front.cam.dir[0] * res.side.cam.dir[0] + res.front.cam.dir[1] * res.side.cam.dir[1]) < 0.1, 'side is at right angles to front');
  // keys: F S T R
  for (const [key, v] of [['t', 'top'], ['f', 'front'], ['s', 'side'], ['r', 'reset']]) {
    await page.keyboard.press(key);
    assert.equal(await page.evaluate(() => window.__humanmac.camera().preset), v, `key ${key}`);
  }
  // the hint names orbiting and the keys
  const hint = page.locator(byTest('camera-hint'));
  assert.ok(await hint.isVisible());
  const text = await hint.textContent();
  assert.match(text, /orbit/i);
  assert.match(text, /Space/);
  assert.match(text, /F S T R/);
  for (const v of ['front', 'side', 'top', 'reset']) assert.match(await page.locator(byTest(`camera-${v}`)).getAttribute('title'), /\([FSTR]\)/);
  assert.deepEqual(errors, []);
});

test('the pose editor opens on a front view with the limbs apart; closing it restores the camera', async () => {
  const { page, errors } = await open({ width: 1280, height: 800 });
  await page.click(byTest('predict'));
  await waitStatus(page, 'done', 300_000);
  await pause(page);
  const before = await page.evaluate(() => window.__humanmac.camera());
  await setField(page, 'mode', 'switch');
  await page.click(byTest('edit-target'));
  await page.waitForFunction(() => window.__humanmac.editorPose && window.__humanmac.camera().preset === 'front');
  await page.waitForTimeout(500);
  await drawnAt(page);
  const m = await page.evaluate(() => window.__humanmac.model);
  const js = await page.evaluate((J) => Array.from({ length: J }, (_, j) => window.__humanmac.editorJointScreen(j)), m.J);
  const idx = (n) => m.joints.indexOf(n);
  // bones of each limb; the left and right limbs' bones do not cross on screen, and each pair of end joints stands apart
  const limb = (names) => names.slice(1).map((n, i) => [js[idx(names[i])], js[idx(n)]]);
  const pairs = [
    [['LShoulder', 'LElbow', 'LWrist'], ['RShoulder', 'RElbow', 'RWrist']],
    [['LHip', 'LKnee', 'LFoot'], ['RHip', 'RKnee', 'RFoot']],
  ];
  for (const [l, r] of pairs) {
    for (const [a, b] of limb(l)) for (const [c, d] of limb(r)) assert.ok(!segmentsCross(a, b, c, d), `${l[0]} and ${r[0]} limbs cross on screen`);
  }
  const apart = ['Shoulder', 'Hip', 'Elbow', 'Wrist', 'Knee', 'Foot'].map((n) => ({ n, dx: js[idx(`L${n}`)].x - js[idx(`R${n}`)].x }));
  console.log(`  editor (front view): left minus right x ${apart.map((a) => `${a.n} ${a.dx.toFixed(0)} px`).join(', ')}`);
  // the body's width faces the camera: shoulders and hips well apart, the figure's left on the viewer's right
  for (const a of apart.slice(0, 2)) assert.ok(a.dx > 20, `${a.n}s apart, left on the viewer's right`);
  await page.screenshot({ path: join(SHOTS, 'editor-front.png') });
  await page.click(byTest('editor-close'));
  await page.waitForFunction(() => !window.__humanmac.editorPose || document.querySelector('[data-testid="pose-editor"]').hidden);
  const back = await page.evaluate(() => window.__humanmac.camera());
  assert.ok(back.dir.every((v, i) => Math.abs(v - before.dir[i]) < 0.05), `camera restored: ${before.dir} -> ${back.dir}`);
  await setField(page, 'mode', 'predict');
  assert.deepEqual(errors, []);
});

test('grid layout: every cell shows its sample and the ground truth whole, over the whole prediction', async () => {
  const { page, errors } = await open({ width: 1280, height: 800 });
  await page.click(byTest('predict'));
  await waitStatus(page, 'done', 300_000);
  await pause(page);
  assert.ok(await page.evaluate(() => window.__humanmac.track.hasGt), 'the default example has a ground truth');
  await page.click(`${byTest('layout')} button[data-layout="grid"]`);
  const t = await page.evaluate(() => window.__humanmac.track);
  let worst = Infinity, checked = 0;
  for (let f = t.T; f < t.timeline; f += 10) {
    const d = await seek(page, f, 'grid');
    for (const sk of d.skeletons.filter((s) => s.kind === 'gt' || s.kind === 'sample')) {
      const rc = d.rects[sk.cell];
      for (const p of sk.joints) {
        const m = Math.min(p.x - rc.x, rc.x + rc.w - p.x, p.y - rc.y, rc.y + rc.h - p.y);
        worst = Math.min(worst, m);
        checked++;
      }
    }
  }
  console.log(`  grid (${t.timeline - t.T} predicted frames, every 10th): ${checked} joints checked; the closest to a cell's edge is ${worst.toFixed(1)} px inside`);
  assert.ok(checked > 0);
  assert.ok(worst >= 4, `a joint within ${worst.toFixed(1)} px of (or beyond) its cell's edge`);
  await page.screenshot({ path: join(SHOTS, 'grid-gt.png') });
  await page.click(`${byTest('layout')} button[data-layout="overlay"]`);
  assert.deepEqual(errors, []);
});

test('drawing on demand: nothing drawn while idle, playback drawn, playback not drawn while the worker samples', async () => {
  const { page, errors } = await open({ width: 1280, height: 800 });
  await page.click(byTest('predict'));
  await waitStatus(page, 'done', 300_000);
  const draws = () => page.evaluate(() => window.__humanmac.renderer.draws);
  const over = async (ms) => {
    const a = await page.evaluate(() => ({ n: window.__humanmac.renderer.draws, ms: window.__humanmac.renderer.drawMs, t: performance.now() }));
    await page.waitForTimeout(ms);
    const b = await page.evaluate(() => ({ n: window.__humanmac.renderer.draws, ms: window.__humanmac.renderer.drawMs, t: performance.now() }));
    return { n: b.n - a.n, perS: ((b.n - a.n) * 1000) / (b.t - a.t), msPer: b.n > a.n ? (b.ms - a.ms) / (b.n - a.n) : 0 };
  };
  const playing = await over(2000);
  await pause(page);
  await page.waitForTimeout(300);
  const idle = await over(2000);
  // an orbit drag draws
  const box = await page.locator(byTest('canvas')).boundingBox();
  const n0 = await draws();
  await page.mouse.move(box.x + box.width * 0.3, box.y + box.height * 0.5);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.45, box.y + box.height * 0.5, { steps: 5 });
  await page.mouse.up();
  await page.waitForTimeout(300);
  const orbit = (await draws()) - n0;
  // the orbit's damping settles (slowly when frames are few): wait until nothing is drawn for a second
  for (let i = 0; i < 60 && (await over(1000)).n > 0; i++);
  // sampling with playback on: a long prediction (100 steps)
  await page.evaluate(() => document.activeElement instanceof HTMLElement && document.activeElement.blur());
  await page.keyboard.press('Space');
  assert.equal(await page.evaluate(() => window.__humanmac.playhead.playing), true);
  await setField(page, 'steps', 100);
  await page.click(byTest('predict'));
  await waitStatus(page, 'sampling', 10_000);
  const sampling = await page.evaluate(() => new Promise((resolve) => {
    const a = { n: window.__humanmac.renderer.draws, t: performance.now() };
    const poll = () => {
      if (document.body.dataset.status === 'sampling') return setTimeout(poll, 20);
      resolve({ n: window.__humanmac.renderer.draws - a.n, s: (performance.now() - a.t) / 1000 });
    };
    poll();
  }));
  await waitStatus(page, 'done', 300_000);
  const after = await over(2000);
  console.log(`  draws: playing ${playing.perS.toFixed(1)}/s (${playing.msPer.toFixed(1)} ms each on the main thread), paused ${idle.n} in 2 s, an orbit drag ${orbit}, while sampling (playing) ${sampling.n} in ${sampling.s.toFixed(2)} s, after it ${after.perS.toFixed(1)}/s`);
  assert.equal(idle.n, 0, 'nothing drawn while paused and idle');
  assert.ok(playing.n >= 2, 'playback is drawn');
  assert.ok(orbit >= 1, 'an orbit drag is drawn');
  assert.ok(sampling.s > 0.3, 'the prediction took long enough to tell');
  assert.ok(sampling.n <= 2, `${sampling.n} draws while sampling`);
  assert.ok(after.n >= 2, 'playback is drawn again afterwards');
  await setField(page, 'steps', 8);
  assert.deepEqual(errors, []);
});
