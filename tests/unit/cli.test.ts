/** The CLI on synthetic JSON and BVH inputs (written by our own code), with the tiny model. */
import { spawnSync } from 'node:child_process';
import { copyFileSync, mkdtempSync, readFileSync, writeFileSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { run } from '../../src/cli/main';
import { createMotion, readModelBvh, writeBvh } from '../../src/bvh';
import { walkMotion } from './bvh-synth';
import { FIXTURES, tinyManifest } from './fixtures';

const dir = mkdtempSync(join(tmpdir(), 'hm-cli-'));
const MODEL = join(FIXTURES, 'tiny.json');
const man = tinyManifest();
const J = man.joints.length;

/** A synthetic walk at `fps` on the H36M skeleton (bvh-synth's), metres, z up: JSON input must match the model's bones. */
function clip(frames: number, fps: number): number[][][] {
  const m = walkMotion(frames, fps);
  return Array.from({ length: frames }, (_, f) => Array.from({ length: J }, (_, j) => Array.from(m.data.slice((f * J + j) * 3, (f * J + j) * 3 + 3))));
}

function writeJson(name: string, frames: number, fps: number): string {
  const p = join(dir, name);
  writeFileSync(p, JSON.stringify({ fps, joints: man.joints, frames: clip(frames, fps) }));
  return p;
}

const quiet = () => undefined;

describe('cli predict', () => {
  it('writes one window per --start with samples, observed frames and ground truth', async () => {
    const input = writeJson('long.json', 200, 50);
    const out = join(dir, 'out.json');
    await run(['predict', '--input', input, '--out', out, '--model', MODEL, '--samples', '3', '--steps', '10', '--start', '0,40,100', '--backend', 'node'], quiet);
    const o = JSON.parse(readFileSync(out, 'utf8'));
    expect(o.model).toBe('tiny');
    expect(o.windows.map((w: { start: number }) => w.start)).toEqual([0, 40, 100]);
    const w = o.windows[1];
    expect(w.observed.length).toBe(25);
    expect(w.samples.length).toBe(3);
    expect(w.samples[0].length).toBe(125);
    expect(w.samples[0][0].length).toBe(J);
    expect(w.ground_truth.length).toBe(100);
    expect(o.windows[2].ground_truth).toBeUndefined(); // 100 + 125 > 200 frames
    // root held at the last observed root position
    const root = w.observed[24][0];
    for (const f of [30, 124]) for (let d = 0; d < 3; d++) expect(w.samples[2][f][0][d]).toBeCloseTo(root[d], 4);
    // different windows, different observations
    expect(o.windows[0].observed[0][1]).not.toEqual(o.windows[1].observed[0][1]);
  });
  it('resamples other frame rates and reads BVH written by our exporter', async () => {
    const input = writeJson('slow.json', 30, 25); // 30 frames at 25 fps -> 59 at 50 fps
    const out = join(dir, 'o2.json');
    await run(['predict', '--input', input, '--out', out, '--model', MODEL, '--samples', '2', '--steps', '5'], quiet);
    const o = JSON.parse(readFileSync(out, 'utf8'));
    expect(o.windows[0].observed.length).toBe(25);
    const frames = clip(150, 50);
    const data = new Float32Array(frames.flat(2));
    const bvh = join(dir, 'in.bvh');
    writeFileSync(bvh, writeBvh(createMotion(150, J, 50, data), man));
    const out3 = join(dir, 'o3.bvh');
    await run(['predict', '--input', bvh, '--out', out3, '--model', MODEL, '--samples', '2', '--steps', '5'], quiet);
    expect(existsSync(out3)).toBe(true);
    expect(existsSync(join(dir, 'o3.1.bvh'))).toBe(true);
    const back = readModelBvh(readFileSync(out3, 'utf8'), man);
    expect(back.frames).toBe(125);
  });
  it('runs switch and control modes', async () => {
    const input = writeJson('sw.json', 150, 50);
    const target = writeJson('target.json', 1, 50);
    const out = join(dir, 'sw-out.json');
    await run(['predict', '--input', input, '--out', out, '--model', MODEL, '--samples', '2', '--steps', '10', '--mode', 'switch', '--target', target], quiet);
    expect(JSON.parse(readFileSync(out, 'utf8')).mode).toBe('switch');
    await run(['predict', '--input', input, '--out', out, '--model', MODEL, '--samples', '2', '--steps', '10', '--mode', 'control', '--parts', 'left_arm,right_leg'], quiet);
    expect(JSON.parse(readFileSync(out, 'utf8')).mode).toBe('control');
  });
  it('--grid linear takes 12 steps and the output says so; the manifest\'s default_grid is the default', async () => {
    const input = writeJson('grid.json', 150, 50);
    const out = join(dir, 'grid-out.json');
    const lines: string[] = [];
    await run(['predict', '--input', input, '--out', out, '--model', MODEL, '--samples', '2', '--steps', '12', '--grid', 'linear'], (l) => lines.push(l));
    const o = JSON.parse(readFileSync(out, 'utf8'));
    expect([o.sampler, o.steps, o.grid]).toEqual(['ddim', 12, 'linear']);
    expect(o.windows[0].samples.length).toBe(2);
    expect(lines.join('\n')).toMatch(/12 ddim steps, linear grid/);
    // without --grid: the manifest's (absent here: uniform)
    await run(['predict', '--input', input, '--out', out, '--model', MODEL, '--samples', '1', '--steps', '10'], quiet);
    expect(JSON.parse(readFileSync(out, 'utf8')).grid).toBe('uniform');
    // a manifest whose default is the linear grid with 12 steps
    const lin = join(dir, 'tiny-linear.json');
    writeFileSync(lin, JSON.stringify({ ...JSON.parse(readFileSync(MODEL, 'utf8')), default_grid: 'linear', default_steps: 12 }));
    copyFileSync(join(FIXTURES, man.onnx), join(dir, man.onnx));
    await run(['predict', '--input', input, '--out', out, '--model', lin, '--samples', '1'], quiet);
    const d = JSON.parse(readFileSync(out, 'utf8'));
    expect([d.steps, d.grid]).toEqual([12, 'linear']);
    // the linear grid at 12 steps is not the uniform grid at 10 (a different sampling)
    await run(['predict', '--input', input, '--out', out, '--model', lin, '--samples', '1', '--steps', '10'], quiet);
    const l10 = JSON.parse(readFileSync(out, 'utf8'));
    await run(['predict', '--input', input, '--out', out, '--model', lin, '--samples', '1', '--steps', '10', '--grid', 'uniform'], quiet);
    const u10 = JSON.parse(readFileSync(out, 'utf8'));
    expect([l10.grid, u10.grid]).toEqual(['linear', 'uniform']);
    expect(l10.windows[0].samples[0][124]).not.toEqual(u10.windows[0].samples[0][124]);
    // its default 12 steps do not fit --grid uniform: the error says where the 12 came from
    await expect(run(['predict', '--input', input, '--out', out, '--model', lin, '--grid', 'uniform'], quiet)).rejects.toThrow(/--steps must divide 1000, got 12 \(the model's default, for its linear grid\): pass --steps/);
  });
  it('clips x0 as the manifest says, records it, and --x0-clip off samples as the reference', async () => {
    const input = writeJson('clip.json', 150, 50);
    const out = join(dir, 'clip-out.json');
    const clipped = join(dir, 'tiny-clip.json');
    // a small margin, so that the clip acts on the random tiny net
    writeFileSync(clipped, JSON.stringify({ ...JSON.parse(readFileSync(MODEL, 'utf8')), x0_clip: 1 }));
    copyFileSync(join(FIXTURES, man.onnx), join(dir, man.onnx));
    const args = ['predict', '--input', input, '--out', out, '--samples', '2', '--steps', '10', '--seed', '3'];
    await run([...args, '--model', clipped], quiet);
    const on = JSON.parse(readFileSync(out, 'utf8'));
    await run([...args, '--model', clipped, '--x0-clip', 'off'], quiet);
    const off = JSON.parse(readFileSync(out, 'utf8'));
    await run([...args, '--model', MODEL], quiet);
    const plain = JSON.parse(readFileSync(out, 'utf8'));
    expect([on.x0_clip, off.x0_clip, plain.x0_clip]).toEqual([1, null, null]);
    expect(off.windows[0].samples).toEqual(plain.windows[0].samples);          // off = no x0_clip in the manifest
    expect(on.windows[0].samples[0][124]).not.toEqual(off.windows[0].samples[0][124]);
    await expect(run([...args, '--model', MODEL, '--x0-clip', 'on'], quiet)).rejects.toThrow(/--x0-clip on: the model's manifest has no x0_clip/);
    await expect(run([...args, '--model', clipped, '--x0-clip', 'maybe'], quiet)).rejects.toThrow(/--x0-clip must be on or off, got "maybe"/);
  });
  it('holds the bones at the observed lengths with --rigid (the manifest default off), records it, and refuses a bad mode', async () => {
    const input = writeJson('rigid.json', 150, 50);
    const out = join(dir, 'rigid-out.json');
    const args = ['predict', '--input', input, '--out', out, '--samples', '3', '--steps', '10', '--seed', '4', '--model', MODEL];
    const bones = (pose: number[][]) => man.parents.slice(1).map((p: number, i: number) => Math.hypot(...[0, 1, 2].map((d) => pose[i + 1][d] - pose[p][d])));
    const runMode = async (mode?: string) => {
      await run([...args, ...(mode ? ['--rigid', mode] : [])], quiet);
      return JSON.parse(readFileSync(out, 'utf8'));
    };
    const [plain, end, x0] = [await runMode(), await runMode('end'), await runMode('x0')];
    expect([plain.rigid, end.rigid, x0.rigid]).toEqual(['off', 'end', 'x0']);
    const obs = end.windows[0].observed as number[][][];
    const ref = bones(obs[0]).map((_: number, b: number) => obs.reduce((s, f) => s + bones(f)[b], 0) / obs.length);
    const worst = (j: { windows: { samples: number[][][][] }[] }) => Math.max(...j.windows[0].samples.flatMap((smp) => smp.slice(25).flatMap((f) => bones(f).map((l: number, b: number) => Math.abs(l - ref[b]) / ref[b]))));
    expect(worst(end)).toBeLessThan(2e-3);      // the JSON rounds positions to 10 um
    expect(worst(plain)).toBeGreaterThan(0.05); // the random tiny net stretches bones a lot
    expect(x0.windows[0].samples[0][124]).not.toEqual(plain.windows[0].samples[0][124]);
    await expect(run([...args, '--rigid', 'always'], quiet)).rejects.toThrow(/--rigid must be one of off, end, x0, both, got "always"/);
  });
  const bad: [string, string[], RegExp][] = [
    ['short input', ['--input', 'SHORT'], /needs 25/],
    ['unknown part', ['--input', 'LONG', '--mode', 'control', '--parts', 'tail'], /unknown body part "tail"/],
    ['bad steps', ['--input', 'LONG', '--steps', '7'], /must divide 1000/],
    ['12 steps on the uniform grid', ['--input', 'LONG', '--steps', '12', '--grid', 'uniform'], /--steps must divide 1000, got 12$/],
    ['too many steps on the linear grid', ['--input', 'LONG', '--steps', '995', '--grid', 'linear'], /--steps must be in 1\.\.990 for --grid linear, got 995/],
    ['bad grid', ['--input', 'LONG', '--grid', 'cubic'], /--grid must be one of uniform, quadratic, linear, signal, got "cubic"/],
    ['missing file', ['--input', '/nope.json'], /not found/],
    ['switch without target', ['--input', 'LONG', '--mode', 'switch'], /needs --target/],
    ['bad option', ['--input', 'LONG', '--frobnicate', '1'], /unknown option --frobnicate/],
  ];
  it.each(bad)('names the problem: %s', async (_n, args, re) => {
    const short = writeJson('short.json', 10, 50), long = writeJson('l.json', 200, 50);
    const a = args.map((v) => (v === 'SHORT' ? short : v === 'LONG' ? long : v));
    await expect(run(['predict', ...a, '--out', join(dir, 'x.json'), '--model', MODEL], quiet)).rejects.toThrow(re);
  });
  it('exits with code 1 and one line on errors', () => {
    const r = spawnSync(join('node_modules', '.bin', 'tsx'), ['src/cli/main.ts', 'predict', '--input', '/nope.bvh', '--out', join(dir, 'x.json'), '--model', MODEL], { encoding: 'utf8' });
    expect(r.status).toBe(1);
    expect(r.stderr.trim().split('\n')).toEqual(['error: input not found: /nope.bvh']);
  });
  it.each([
    [['--steps', '12', '--grid', 'uniform'], 'error: --steps must divide 1000, got 12'],
    [['--grid', 'trailing'], 'error: --grid must be one of uniform, quadratic, linear, signal, got "trailing"'],
  ])('exits with code 1 and one line for a step count or grid that does not fit: %j', (args, line) => {
    const input = writeJson('exit.json', 150, 50);
    const r = spawnSync(join('node_modules', '.bin', 'tsx'), ['src/cli/main.ts', 'predict', '--input', input, '--out', join(dir, 'x.json'), '--model', MODEL, ...args], { encoding: 'utf8' });
    expect(r.status).toBe(1);
    expect(r.stderr.trim().split('\n')).toEqual([line]);
    expect(existsSync(join(dir, 'x.json'))).toBe(false);
  });
});
