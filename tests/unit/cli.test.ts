/** The CLI on synthetic JSON and BVH inputs (written by our own code), with the tiny model. */
import { spawnSync } from 'node:child_process';
import { mkdtempSync, readFileSync, writeFileSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { run } from '../../src/cli/main';
import { createMotion, readModelBvh, writeBvh } from '../../src/bvh';
import { FIXTURES, tinyManifest } from './fixtures';

const dir = mkdtempSync(join(tmpdir(), 'hm-cli-'));
const MODEL = join(FIXTURES, 'tiny.json');
const man = tinyManifest();
const J = man.joints.length;

/** A synthetic walking-ish clip at `fps`: a rest pose swinging its limbs, root moving forward. */
function clip(frames: number, fps: number): number[][][] {
  return Array.from({ length: frames }, (_, f) => Array.from({ length: J }, (_, j) => {
    const t = f / fps;
    return [0.3 * t + 0.1 * Math.sin(j + 3 * t) * (j > 0 ? 1 : 0), 0.05 * j * (j % 2 ? 1 : -1), 0.9 + (j > 6 ? 0.3 : -0.4) * (j > 0 ? 1 : 0) + 0.02 * Math.cos(2 * t + j)];
  }));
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
  const bad: [string, string[], RegExp][] = [
    ['short input', ['--input', 'SHORT'], /needs 25/],
    ['unknown part', ['--input', 'LONG', '--mode', 'control', '--parts', 'tail'], /unknown body part "tail"/],
    ['bad steps', ['--input', 'LONG', '--steps', '7'], /must divide 1000/],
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
});
