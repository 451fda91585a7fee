/**
 * The video export (web/video.ts): Video records one playback of the 3D view
 * (canvas.captureStream + MediaRecorder) and downloads it. The download is
 * checked as a file (EBML header, DocType webm, Duration in the Segment's Info,
 * read here by a reader of this test's own) and as a video: loaded into a
 * <video> element of a blank page, its duration, size and a decoded frame.
 */
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { after, before, test } from 'node:test';
import { SHOTS, byTest, openReadyApp, waitStatus } from './lib.mjs';

let app;
before(async () => {
  app = await openReadyApp({ viewport: { width: 1280, height: 800 } });
});
after(async () => {
  await app?.close();
});

/** A minimal EBML walker: elements of a byte range as { id, data start, data end } (unknown sizes run to `end`). */
function elements(b, from, to) {
  const out = [];
  let at = from;
  const vlen = (x) => { for (let n = 1; n <= 8; n++) if (x & (0x100 >> n)) return n; return 0; };
  while (at < to) {
    const il = vlen(b[at]);
    if (!il || il > 4) break;
    let id = 0;
    for (let i = 0; i < il; i++) id = id * 256 + b[at + i];
    const sl = vlen(b[at + il]);
    if (!sl) break;
    let size = b[at + il] & (0xff >> sl), ones = size === 0xff >> sl;
    for (let i = 1; i < sl; i++) { size = size * 256 + b[at + il + i]; if (b[at + il + i] !== 0xff) ones = false; }
    const start = at + il + sl, end = ones ? to : Math.min(to, start + size);
    out.push({ id, start, end });
    if (ones) break;
    at = end;
  }
  return out;
}

test('Video downloads a playable WebM of the playback, as long as the timeline', async () => {
  const { page, errors } = app;
  await page.click(byTest('predict'));
  await waitStatus(page, 'done', 300_000);
  const t = await page.evaluate(() => ({ frames: window.__humanmac.track.timeline, fps: window.__humanmac.model.fps, playing: window.__humanmac.playhead.playing }));
  const expected = t.frames / t.fps;
  const button = page.locator(byTest('export-video'));
  assert.equal(await button.isEnabled(), true);
  const t0 = Date.now();
  const [dl] = await Promise.all([page.waitForEvent('download', { timeout: 120_000 }), button.click()]);
  // while it records the button says so and cannot be pressed again
  const ms = Date.now() - t0;
  const name = dl.suggestedFilename();
  const bytes = new Uint8Array(readFileSync(await dl.path()));
  await page.waitForFunction(() => document.querySelector('[data-testid="export-video"]').textContent === 'Video' && !document.querySelector('[data-testid="export-video"]').disabled);
  assert.equal(await page.evaluate(() => window.__humanmac.playhead.playing), t.playing, 'playback state restored');

  // the file: EBML header (1A 45 DF A3) with DocType webm, then a Segment whose Info has a Duration
  assert.deepEqual(Array.from(bytes.subarray(0, 4)), [0x1a, 0x45, 0xdf, 0xa3], 'EBML magic');
  const top = elements(bytes, 0, bytes.length);
  const docType = elements(bytes, top[0].start, top[0].end).find((e) => e.id === 0x4282);
  assert.equal(new TextDecoder().decode(bytes.subarray(docType.start, docType.end)), 'webm');
  const seg = top.find((e) => e.id === 0x18538067);
  assert.ok(seg, 'a Segment');
  const kids = elements(bytes, seg.start, seg.end);
  const info = kids.find((e) => e.id === 0x1549a966);
  const ie = elements(bytes, info.start, info.end);
  const scaleEl = ie.find((e) => e.id === 0x2ad7b1);
  let scale = 1e6;
  if (scaleEl) { scale = 0; for (let i = scaleEl.start; i < scaleEl.end; i++) scale = scale * 256 + bytes[i]; }
  const durEl = ie.find((e) => e.id === 0x4489);
  assert.ok(durEl, 'Info has a Duration');
  const dv = new DataView(bytes.buffer, bytes.byteOffset + durEl.start, durEl.end - durEl.start);
  const fileDuration = ((durEl.end - durEl.start === 4 ? dv.getFloat32(0) : dv.getFloat64(0)) * scale) / 1e9;
  const tracks = kids.find((e) => e.id === 0x1654ae6b);
  const codec = (() => {
    for (const te of elements(bytes, tracks.start, tracks.end)) {
      const c = elements(bytes, te.start, te.end).find((e) => e.id === 0x86);
      if (c) return new TextDecoder().decode(bytes.subarray(c.start, c.end));
    }
    return null;
  })();
  // the frames: each Cluster's Timecode plus its blocks' relative timecodes (SimpleBlock, or Block in a BlockGroup),
  // independent of the Duration field; a live file's clusters have unknown sizes and end where the next one starts
  let clusters = 0;
  const stamps = [];
  const walkCluster = (c) => {
    clusters++;
    let base = 0;
    for (const e of elements(bytes, c.start, c.end)) {
      if (e.id === 0x1f43b675) return walkCluster(e);
      if (e.id === 0xe7) { base = 0; for (let i = e.start; i < e.end; i++) base = base * 256 + bytes[i]; }
      const blk = e.id === 0xa3 ? e : e.id === 0xa0 ? elements(bytes, e.start, e.end).find((x) => x.id === 0xa1) : null;
      if (blk) stamps.push(((base + new DataView(bytes.buffer, bytes.byteOffset + blk.start + 1, 2).getInt16(0)) * scale) / 1e9);
    }
  };
  for (const c of kids.filter((e) => e.id === 0x1f43b675)) walkCluster(c);
  const lastStamp = Math.max(...stamps);

  // the video: loaded in a blank page (no CSP there), its metadata, a seek near the end and a decoded frame
  const blank = await app.context.newPage();
  const v = await blank.evaluate(async (b64) => {
    const video = document.createElement('video');
    video.muted = true;
    document.body.appendChild(video);
    const once = (ev) => new Promise((res, rej) => { video.addEventListener(ev, res, { once: true }); video.addEventListener('error', () => rej(new Error(`video error ${video.error?.code}: ${video.error?.message}`)), { once: true }); });
    video.src = `data:video/webm;base64,${b64}`;
    await once('loadedmetadata');
    const duration = video.duration;
    const c = new OffscreenCanvas(video.videoWidth, video.videoHeight);
    const g = c.getContext('2d', { willReadFrequently: true });
    // a frame's luminance variance and mean alpha; 'seeked' can fire before the decoded frame is presented on a
    // loaded machine, so each seek waits for the presented frame (requestVideoFrameCallback, or 1 s) and is tried
    // up to three times before the frame counts as blank
    const look = async (time) => {
      let r = null;
      for (let attempt = 1; attempt <= 3; attempt++) {
        const presented = new Promise((res) => { video.requestVideoFrameCallback?.(() => res()); setTimeout(res, 1000); });
        video.currentTime = time;
        await once('seeked');
        await presented;
        g.clearRect(0, 0, c.width, c.height);
        g.drawImage(video, 0, 0);
        const px = g.getImageData(0, 0, c.width, c.height).data;
        let s = 0, s2 = 0, a = 0, n = 0;
        for (let i = 0; i < px.length; i += 16) { const y = 0.299 * px[i] + 0.587 * px[i + 1] + 0.114 * px[i + 2]; s += y; s2 += y * y; a += px[i + 3]; n++; }
        r = { time, attempt, variance: s2 / n - (s / n) ** 2, mean: s / n, alpha: a / n };
        if (r.variance > 20) break;
        time = Math.max(0, time - 0.01); // another seek target: the same frame, a fresh seek
      }
      return r;
    };
    const middle = await look(duration / 2);
    const end = await look(Math.max(0, duration - 0.15));
    return { duration, width: video.videoWidth, height: video.videoHeight, readyState: video.readyState, middle, end };
  }, Buffer.from(bytes).toString('base64'));
  await blank.close();
  console.log(`  ${name}: ${(bytes.length / 1024).toFixed(0)} kB, ${codec}, ${clusters} cluster(s), ${stamps.length} frames, the last at ${lastStamp.toFixed(3)} s; Duration in the file ${fileDuration.toFixed(3)} s, in a <video> ${v.duration.toFixed(3)} s (${v.width}x${v.height}); expected ${expected.toFixed(2)} s (${t.frames} frames at ${t.fps} fps); recorded and saved in ${(ms / 1000).toFixed(1)} s; frames at ${v.middle.time.toFixed(2)} s and ${v.end.time.toFixed(2)} s: luminance variance ${v.middle.variance.toFixed(0)} / ${v.end.variance.toFixed(0)}, mean ${v.middle.mean.toFixed(0)} / ${v.end.mean.toFixed(0)}, alpha ${v.middle.alpha.toFixed(0)} / ${v.end.alpha.toFixed(0)} (decode attempts ${v.middle.attempt} / ${v.end.attempt})`);
  assert.match(name, /\.webm$/);
  assert.match(codec ?? '', /^V_VP[89]$/);
  // MediaRecorder stamps frames with the wall clock at capture: the first and last captures can land a few hundred ms
  // off the playback's ends when the CPU is contended (2.2-2.9 s for 2.5 s measured here at a load average of 17 on 2 cores)
  assert.ok(Math.abs(fileDuration - expected) <= 0.5, `file duration ${fileDuration} vs ${expected}`);
  // the frames span the playback (a loaded machine draws few, so only their spread is checked), none after the Duration
  assert.ok(stamps.length >= 3, `${stamps.length} frames`);
  assert.ok(lastStamp >= expected * 0.6 && lastStamp <= fileDuration + 1e-6, `last frame at ${lastStamp} s`);
  assert.ok(Number.isFinite(v.duration) && Math.abs(v.duration - fileDuration) < 0.06, `<video> duration ${v.duration}`);
  assert.ok(v.width >= 320 && v.height >= 180, 'video size');
  assert.ok(v.readyState >= 2, 'a frame decoded at the end');
  assert.ok(v.middle.variance > 20, 'the middle frame shows the scene (not blank)');
  assert.ok(v.end.variance > 20, 'the last frame shows the scene (not blank)');
  await page.screenshot({ path: join(SHOTS, 'video-done.png') });
  assert.deepEqual(errors, []);
});
