/**
 * Limits and clear errors (issue 12): BVH limits and linear-time parsing,
 * magnitudes, messages (one line, escaped, short), motion JSON, manifests,
 * strict CLI flags. Every case checks the error type and what the message says.
 */
import { mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { BvhError } from '../../src/bvh/error';
import { importBvh } from '../../src/bvh/index';
import { isDecimal, parseBvh } from '../../src/bvh/parse';
import { writeBvh } from '../../src/bvh/write';
import { CliError, intArg, listArg, run } from '../../src/cli/main';
import { LIMITS } from '../../src/limits';
import { ManifestError, parseManifest } from '../../src/manifest';
import { escapeControl, oneLine, shortList } from '../../src/message';
import { MotionJsonError, checkBoneLengths, parseMotionJson, resampleClip } from '../../src/motion-json';
import { withTPose } from './bvh-conventions';
import { H36M, H36M_BONES, walkMotion } from './bvh-synth';
import { FIXTURES, tinyManifest } from './fixtures';

const ROOT_ONLY = (offset: string, row: string, frames = 1, frameTime = '0.01'): string =>
  ['HIERARCHY', 'ROOT a', '{', `OFFSET ${offset}`, 'CHANNELS 3 Xposition Yposition Zposition', 'End Site', '{', 'OFFSET 0 1 0', '}', '}', 'MOTION', `Frames: ${frames}`, `Frame Time: ${frameTime}`, ...Array(frames).fill(row)].join('\n');

function bvhError(f: () => unknown): BvhError {
  try {
    f();
  } catch (e) {
    expect(e).toBeInstanceOf(BvhError);
    return e as BvhError;
  }
  throw new Error('no error thrown');
}

describe('messages', () => {
  it('escape control characters, stay on one line, at most 300 characters', () => {
    expect(escapeControl('a\x1b[31mred\nb\tc\u202ed\x7f')).toBe('a\\x1b[31mred\\nb\\tc\\u{202e}d\\x7f');
    const long = oneLine('x'.repeat(1000) + '\n' + 'end');
    expect(long.length).toBe(300);
    expect(long).not.toMatch(/\n/);
    expect(long.endsWith('end')).toBe(true);
    expect(shortList(Array.from({ length: 40 }, (_, i) => `j${i}`), 3)).toBe('j0, j1, j2, ... (40 in all)');
  });

  it('a joint name with a terminal escape sequence reaches the message escaped', () => {
    const t = writeBvh(walkMotion(5), H36M, { names: H36M.joints.map((n, i) => (i === 3 ? 'R\x1b]0;pwned\x07Foot' : n)) }).replace(/Frames: 5/, 'Frames: 6');
    const e = bvhError(() => parseBvh(t));
    expect(e.message).toMatch(/truncated/);
    const mapped = bvhError(() => importBvh(writeBvh(walkMotion(5), H36M, { names: H36M.joints.map((n, i) => (i === 3 ? '\x1b[2JThing' : i === 6 ? 'Other' : n)) }), H36M, { fps: 50 }));
    expect(mapped.message).not.toMatch(/[\x00-\x1f]/);
    expect(mapped.message).toContain('\\x1b[2JThing');
    expect(mapped.message.length).toBeLessThanOrEqual(300);
  });
});

describe('BVH limits', () => {
  it('numbers: a plain-decimal scanner (no hex, Infinity, NaN, 1e, .), 100k-digit tokens refused by length', () => {
    for (const ok of ['0', '-1.5', '+.5', '5.', '1e3', '1.2E-7', '007']) expect(isDecimal(ok)).toBe(true);
    for (const bad of ['', '.', '-', '1e', '0x10', 'Infinity', 'NaN', '1.2.3', '1e+', ' 1', '1,5', '١']) expect(isDecimal(bad)).toBe(false);
    const e = bvhError(() => parseBvh(ROOT_ONLY(`${'1'.repeat(100_000)}x 0 0`, '0 0 0')));
    expect(e.line).toBe(4);
    expect(e.message).toMatch(/a 100001-character token .*numbers have at most 64/);
    expect(bvhError(() => parseBvh(ROOT_ONLY('0 0 0', `${'9'.repeat(100_000)} 0 0`))).message).toMatch(/motion row 1, value 1: a 100000-character token/);
  });

  it('magnitudes: beyond 1e7 file units refused with the line; 1e39 (beyond float32) too', () => {
    for (const v of ['1e39', '1e27', '-2e7', '1e300']) {
      const e = bvhError(() => parseBvh(ROOT_ONLY(`0 ${v} 0`, '0 0 0')));
      expect(e.line).toBe(4);
      expect(e.message).toMatch(/OFFSET: .* is out of range \(\|value\| <= 1e\+7\)/);
      expect(bvhError(() => parseBvh(ROOT_ONLY('0 0 0', `0 0 ${v}`))).line).toBe(14);
    }
    // within the parse limit but beyond 100 m once in metres: named by joint
    const big = writeBvh(walkMotion(5), H36M, { units: 'mm' }).replace(/\n(-?[\d.]+) (-?[\d.]+) (-?[\d.]+) /g, (_m, a, b, c) => `\n${a} ${b} ${Number(c) + 500_000} `);
    expect(bvhError(() => importBvh(big, H36M, { fps: 50 })).message).toMatch(/joint \w+ .* m from the origin in frame 1: positions must be within 100 m/);
  });

  it('all-zero OFFSETs (a figure that is a point) are refused, not retargeted', () => {
    const flat = writeBvh(walkMotion(20), H36M, { lengthChannels: false }).replace(/OFFSET [^\n]*/g, 'OFFSET 0 0 0');
    expect(bvhError(() => importBvh(flat, H36M, { fps: 50 })).message).toMatch(/the figure is a point in every frame .* OFFSETs are all zero/);
  });

  it('End Sites, joints, nesting depth and name length are capped; 9999 End Sites on a root refused', () => {
    const ends = ['HIERARCHY', 'ROOT r', '{', 'OFFSET 0 0 0', 'CHANNELS 1 Xrotation'];
    for (let i = 0; i < 9999; i++) ends.push('End Site', '{', 'OFFSET 0 1 0', '}');
    ends.push('}', 'MOTION', 'Frames: 1', 'Frame Time: 0.01', '0');
    expect(bvhError(() => parseBvh(ends.join('\n'))).message).toMatch(/more than 1000 End Sites \(the limit\)/);
    // 999 End Sites parse and get unique names
    const few = ends.slice(0, 5 + 4 * 999).concat('}', 'MOTION', 'Frames: 1', 'Frame Time: 0.01', '0');
    const b = parseBvh(few.join('\n'));
    expect(new Set(b.joints.map((j) => j.name)).size).toBe(1000);
    const deep = ['HIERARCHY'];
    for (let i = 0; i <= LIMITS.maxDepth; i++) deep.push(`${i ? 'JOINT' : 'ROOT'} j${i}`, '{', 'OFFSET 0 1 0', 'CHANNELS 1 Xrotation');
    expect(bvhError(() => parseBvh(deep.join('\n'))).message).toMatch(/nested deeper than 500 levels/);
    expect(bvhError(() => parseBvh(ROOT_ONLY('0 0 0', '0 0 0').replace('ROOT a', `ROOT ${'n'.repeat(300)}`))).message).toMatch(/name of 300 characters \(at most 256\)/);
  });

  it('Frame Time between 0.1 ms and 1 s, duration at most an hour, frame count digits', () => {
    for (const t of ['10', '3600', '0.00001']) expect(bvhError(() => parseBvh(ROOT_ONLY('0 0 0', '0 0 0', 2, t))).message).toMatch(/bad Frame Time .* expected 0.0001 to 1 s per frame/);
    const long = bvhError(() => parseBvh(ROOT_ONLY('0 0 0', '0 0 0', 4000, '1')));
    expect(long.message).toMatch(/4000 frames of 1 s last 4000 s, more than the limit of 3600 s/);
    expect(bvhError(() => parseBvh(ROOT_ONLY('0 0 0', '0 0 0').replace('Frames: 1', `Frames: ${'9'.repeat(5000)}`))).message).toMatch(/5000-digit frame count/);
  });

  it('frames after resampling are capped before allocating', () => {
    const e = bvhError(() => importBvh(writeBvh(walkMotion(30), H36M), H36M, { fps: 1e6 }));
    expect(e.message).toMatch(/make \d+ frames at 1000000 fps, more than the limit of 400000/);
  });
});

describe('motion JSON', () => {
  const J = H36M.joints;
  const frames = (m = walkMotion(30)): number[][][] => Array.from({ length: m.frames }, (_, f) => J.map((_, j) => Array.from(m.data.slice((f * 17 + j) * 3, (f * 17 + j) * 3 + 3))));
  const json = (o: Record<string, unknown>): string => JSON.stringify({ fps: 50, joints: J, frames: frames(), ...o });
  const err = (f: () => unknown, re: RegExp): void => {
    expect(f).toThrow(MotionJsonError);
    expect(f).toThrow(re);
  };

  it('fps within [1, 10000], duration at most an hour, 100 m, finite, resampled frames capped', () => {
    for (const fps of [1e-9, 0, -1, 1e6, 'x']) err(() => parseMotionJson(json({ fps }), J, 'a.json'), /^a\.json: "fps" must be a number in \[1, 10000\]/);
    err(() => parseMotionJson(json({ fps: 1, frames: Array(4000).fill(frames()[0]) }), J, 'a.json'), /4000 frames at 1 fps last 3999 s, more than the limit of 3600 s/);
    const far = frames();
    far[3][5] = [0, 1e25, 0];
    err(() => parseMotionJson(json({ frames: far }), J, 'a.json'), /a\.json: frame 3, joint LKnee is beyond 100 m from the origin/);
    const nan = JSON.stringify({ fps: 50, joints: J, frames: frames() }).replace(/\[\[\[[^\]]*\]/, '[[[null,0,0]');
    err(() => parseMotionJson(nan, J, 'a.json'), /frame 0, joint Hip must be \[x, y, z\] finite numbers/);
    const clip = parseMotionJson(json({ fps: 10000 }), J, 'a.json');
    expect(resampleClip(clip, 50).frames).toBe(1);
    expect(() => resampleClip({ ...clip, fps: 1 }, 1e6)).toThrow(/more than the limit of 400000/);
  });

  it('bone lengths: the model-size skeleton passes, 100x (centimetres) and 2x are refused, saying so', () => {
    const ok = parseMotionJson(json({}), J, 'a.json');
    expect(checkBoneLengths(ok, H36M.parents, H36M_BONES, 'a.json').scale).toBeCloseTo(1, 2);
    const scaled = (k: number) => parseMotionJson(json({ frames: frames().map((f) => f.map((p) => p.map((v) => v * k))) }), J, 'a.json');
    // 100x (centimetres read as metres) is already beyond 100 m; 10x reaches the skeleton check
    expect(() => scaled(100)).toThrow(/a\.json: frame 0, joint \w+ is beyond 100 m/);
    expect(() => checkBoneLengths(scaled(10), H36M.parents, H36M_BONES, 'a.json')).toThrow(/a\.json: the skeleton is 10\.0x the model's .* other units than metres\?; refused, not rescaled/);
    expect(() => checkBoneLengths(scaled(2), H36M.parents, H36M_BONES, 'a.json')).toThrow(MotionJsonError);
    expect(checkBoneLengths(scaled(1.3), H36M.parents, H36M_BONES, 'a.json').scale).toBeCloseTo(1.3, 2);
  });
});

describe('manifests: each field checked, the error names the manifest and the field', () => {
  const good = () => JSON.parse(JSON.stringify(tinyManifest())) as Record<string, unknown>;
  const cases: [string, (m: Record<string, unknown>) => void, RegExp][] = [
    ['t_his 0', (m) => { m.t_his = 0; }, /field "t_his" must be an integer in \[1, 1000\], got 0/],
    ['t_his 100000', (m) => { m.t_his = 100000; }, /field "t_his" must be an integer in \[1, 1000\], got 100000/],
    ['t_pred 0', (m) => { m.t_pred = 0; }, /field "t_pred"/],
    ['fps 0', (m) => { m.fps = 0; }, /field "fps" must be an integer in \[1, 1000\], got 0/],
    ['fps 1e6', (m) => { m.fps = 1e6; }, /field "fps"/],
    ['fps string', (m) => { m.fps = '50'; }, /field "fps" .* got "50"/],
    ['all parents 0', (m) => { m.parents = (m.parents as number[]).map((_, i) => (i ? 0 : -1)); }, /field "parents"\[2\] = 0 does not match the h36m skeleton \(1\)/],
    ['all parents 0, unknown dataset', (m) => { m.dataset = 'mine'; m.parents = (m.parents as number[]).map((_, i) => (i ? 0 : -1)); }, /every joint hangs from the root/],
    ['bone_lengths 1e300', (m) => { (m.bone_lengths as number[])[4] = 1e300; }, /field "bone_lengths"\[4\] = 1e\+300: .* \(0, 2\] m/],
    ['bone_lengths 0', (m) => { (m.bone_lengths as number[])[4] = 0; }, /field "bone_lengths"\[4\]/],
    ['switch_frames 0', (m) => { m.switch_frames = 0; }, /field "switch_frames"/],
    ['switch_frames > t_pred', (m) => { m.switch_frames = 101; }, /field "switch_frames" must be in \[1, t_pred = 100\]/],
    ['n_pre > N', (m) => { m.n_pre = 126; }, /field "n_pre" must be between 1 and t_his \+ t_pred \(125\)/],
    ['late_t', (m) => { m.late_t = 5000; }, /field "late_t"/],
    ['onnx path', (m) => { m.onnx = '../../etc/passwd.onnx'; }, /field "onnx" must be a file name beside the manifest/],
    ['schedule s', (m) => { m.schedule = { kind: 'cosine', s: 1e9 }; }, /field "schedule"/],
    ['joints renamed', (m) => { (m.joints as string[])[3] = 'Foot'; }, /field "joints" must be the h36m skeleton/],
    ['bytes', (m) => { m.bytes = -1; }, /field "bytes"/],
    ['mod_test NaN-ish', (m) => { m.mod_test = null; }, /field "mod_test"/],
    ['cond_per unknown', (m) => { m.cond_per = 'batch'; }, /field "cond_per" must be "window" or "sample"/],
    ['group empty', (m) => { (m.groups as Record<string, number[]>).torso = []; }, /field "groups.torso"/],
  ];
  it.each(cases)('%s', (_n, mutate, re) => {
    const m = good();
    mutate(m);
    expect(() => parseManifest(m, 'bad.json')).toThrow(ManifestError);
    expect(() => parseManifest(m, 'bad.json')).toThrow(/^model manifest bad\.json: /);
    expect(() => parseManifest(m, 'bad.json')).toThrow(re);
  });
});

describe('CLI flags and inputs', () => {
  const dir = mkdtempSync(join(tmpdir(), 'hm-limits-'));
  const MODEL = join(FIXTURES, 'tiny.json');
  const quiet = () => undefined;

  it('integers are decimal digits only; list entries are never empty', () => {
    expect(intArg('8', 'steps', 0, 1, 10)).toBe(8);
    for (const v of ['0x8', '8.0', '1e1', ' 8', '+8', '-1', '', '٨']) expect(() => intArg(v, 'steps', 0, 0, 100)).toThrow(/--steps must be a decimal integer in \[0, 100\], got/);
    expect(listArg('0,40, 100', 'start')).toEqual(['0', '40', '100']);
    for (const v of ['0,,5', ',1', '1,', '']) expect(() => listArg(v, 'start')).toThrow(CliError);
    expect(() => listArg('0,,5', 'start')).toThrow(/--start: entry 2 of "0,,5" is empty/);
  });

  it('run refuses --steps 0x8 and --start 0,,5 and --parts with an empty entry', async () => {
    const input = join(dir, 'w.json');
    const w = walkMotion(150);
    writeFileSync(input, JSON.stringify({ fps: 50, joints: H36M.joints, frames: Array.from({ length: 150 }, (_, f) => H36M.joints.map((_, j) => Array.from(w.data.slice((f * 17 + j) * 3, (f * 17 + j) * 3 + 3)))) }));
    const base = ['predict', '--input', input, '--out', join(dir, 'o.json'), '--model', MODEL];
    await expect(run([...base, '--steps', '0x8'], quiet)).rejects.toThrow(/--steps must be a decimal integer in \[1, 1000\], got "0x8"/);
    await expect(run([...base, '--start', '0,,5'], quiet)).rejects.toThrow(/--start: entry 2 of "0,,5" is empty/);
    await expect(run([...base, '--mode', 'control', '--parts', 'left_arm,,right_leg'], quiet)).rejects.toThrow(/--parts: entry 2/);
  });

  it('JSON input 100x the model\'s size is refused naming the file; a wrong n_pre is named in the manifest', async () => {
    const m = walkMotion(150);
    const fr = (k: number) => Array.from({ length: 150 }, (_, f) => H36M.joints.map((_, j) => Array.from(m.data.slice((f * 17 + j) * 3, (f * 17 + j) * 3 + 3)).map((v) => v * k)));
    const big = join(dir, 'big.json');
    writeFileSync(big, JSON.stringify({ fps: 50, joints: H36M.joints, frames: fr(100) }));
    await expect(run(['predict', '--input', big, '--out', join(dir, 'o.json'), '--model', MODEL], quiet)).rejects.toThrow(/^big\.json: frame 0, joint \w+ is beyond 100 m/);
    writeFileSync(big, JSON.stringify({ fps: 50, joints: H36M.joints, frames: fr(10) }));
    await expect(run(['predict', '--input', big, '--out', join(dir, 'o.json'), '--model', MODEL], quiet)).rejects.toThrow(/^big\.json: the skeleton is 10\.0x the model's/);
    const good = join(dir, 'good.json');
    writeFileSync(good, JSON.stringify({ fps: 50, joints: H36M.joints, frames: fr(1) }));
    const wrong = join(dir, 'tiny.json');
    writeFileSync(wrong, JSON.stringify({ ...JSON.parse(readFileSync(MODEL, 'utf8')), n_pre: 19 }));
    writeFileSync(join(dir, 'tiny.onnx'), readFileSync(join(FIXTURES, 'tiny.onnx')));
    const e = await run(['predict', '--input', good, '--out', join(dir, 'o.json'), '--model', wrong, '--steps', '10', '--samples', '1'], quiet).catch((x: Error) => x);
    expect(e).toBeInstanceOf(CliError);
    expect((e as Error).message).toMatch(/^model manifest tiny\.json: fields "n_pre" \(19\) and "channels" \(48\) do not fit tiny\.onnx: onnxruntime says /);
    expect((e as Error).message).not.toMatch(/\n/);
    expect((e as Error).message.length).toBeLessThanOrEqual(300);
  });

  it('a BVH with a T-pose frame 0: dropped, so --start 0 observes motion, and the feet are on the floor', async () => {
    const walk = walkMotion(160);
    const bvh = join(dir, 't.bvh');
    writeFileSync(bvh, writeBvh(withTPose(walk), H36M));
    const out = join(dir, 't.json');
    await run(['predict', '--input', bvh, '--out', out, '--model', MODEL, '--steps', '10', '--samples', '1', '--start', '0'], quiet);
    const o = JSON.parse(readFileSync(out, 'utf8'));
    const obs: number[][][] = o.windows[0].observed;
    // no 60-90 cm jump in the first observed frames (a joint moves at most ~10 cm per frame in this walk)
    const jump = Math.max(...obs.slice(1).map((f, i) => Math.max(...f.map((p, j) => Math.hypot(p[0] - obs[i][j][0], p[1] - obs[i][j][1], p[2] - obs[i][j][2])))));
    expect(jump).toBeLessThan(0.2);
    const feet = o.windows[0].observed.concat(o.windows[0].ground_truth).flatMap((f: number[][]) => [f[3][2], f[6][2]]);
    expect(Math.min(...feet)).toBeGreaterThanOrEqual(-1e-4);
    expect(Math.min(...feet)).toBeLessThan(0.05);
  });
});
