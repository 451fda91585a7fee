/**
 * Synthetic BVH text for the e2e tests (no dataset files in the repo): a
 * CMU/MotionBuilder-named skeleton in centimetres, y up, walking in place with
 * swinging legs and arms. `frames` at `fps`.
 */
const J = (name, offset, children = [], end = null) => ({ name, offset, children, end });

const SKELETON = J('Hips', [0, 0, 0], [
  J('LeftUpLeg', [9, -3, 0], [J('LeftLeg', [0, -44, 0], [J('LeftFoot', [0, -43, 0], [], [0, -5, 12])])]),
  J('RightUpLeg', [-9, -3, 0], [J('RightLeg', [0, -44, 0], [J('RightFoot', [0, -43, 0], [], [0, -5, 12])])]),
  J('Spine', [0, 10, 0], [
    J('Spine1', [0, 15, 0], [
      J('Neck', [0, 20, 0], [J('Head', [0, 9, 0], [], [0, 16, 0])]),
      J('LeftShoulder', [4, 17, 0], [J('LeftArm', [13, 0, 0], [J('LeftForeArm', [28, 0, 0], [J('LeftHand', [25, 0, 0], [], [8, 0, 0])])])]),
      J('RightShoulder', [-4, 17, 0], [J('RightArm', [-13, 0, 0], [J('RightForeArm', [-28, 0, 0], [J('RightHand', [-25, 0, 0], [], [-8, 0, 0])])])]),
    ]),
  ]),
]);

/** Rotation of one joint at time t, degrees about x, y, z (the file lists them Z Y X). */
function rotation(name, t) {
  const w = 2 * Math.PI * 0.9 * t;
  const s = Math.sin(w);
  switch (name) {
    case 'LeftUpLeg': return [-28 * s, 0, 0];
    case 'RightUpLeg': return [28 * s, 0, 0];
    case 'LeftLeg': return [30 * Math.max(0, Math.sin(w + 0.6)), 0, 0];
    case 'RightLeg': return [30 * Math.max(0, -Math.sin(w + 0.6)), 0, 0];
    case 'LeftArm': return [0, 24 * s, -72];
    case 'RightArm': return [0, 24 * s, 72];
    case 'LeftForeArm': return [0, -20, 0];
    case 'RightForeArm': return [0, 20, 0];
    case 'Spine': return [0, 6 * s, 0];
    default: return [0, 0, 0];
  }
}

export function syntheticBvh({ frames = 200, fps = 120, speed = 110 } = {}) {
  const lines = ['HIERARCHY'];
  const order = [];
  const write = (j, depth, root) => {
    const pad = '\t'.repeat(depth);
    lines.push(`${pad}${root ? 'ROOT' : 'JOINT'} ${j.name}`, `${pad}{`, `${pad}\tOFFSET ${j.offset.map((v) => v.toFixed(5)).join(' ')}`);
    lines.push(`${pad}\tCHANNELS ${root ? '6 Xposition Yposition Zposition ' : '3 '}Zrotation Yrotation Xrotation`);
    order.push(j.name);
    for (const c of j.children) write(c, depth + 1, false);
    if (j.end) lines.push(`${pad}\tEnd Site`, `${pad}\t{`, `${pad}\t\tOFFSET ${j.end.map((v) => v.toFixed(5)).join(' ')}`, `${pad}\t}`);
    lines.push(`${pad}}`);
  };
  write(SKELETON, 0, true);
  lines.push('MOTION', `Frames: ${frames}`, `Frame Time: ${(1 / fps).toFixed(7)}`);
  for (let f = 0; f < frames; f++) {
    const t = f / fps;
    const row = [0, 95 + 2 * Math.abs(Math.sin(2 * Math.PI * 0.9 * t)), speed * t];
    for (const name of order) {
      const [x, y, z] = rotation(name, t);
      row.push(z, y, x);
    }
    lines.push(row.map((v) => v.toFixed(4)).join(' '));
  }
  return lines.join('\n') + '\n';
}

export const MALFORMED_BVH = 'HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0 0 0 0\n';

export function unmappableBvh() {
  return syntheticBvh({ frames: 60 }).replace(/\b(Left|Right)(UpLeg|Leg|Foot|Arm|ForeArm|Hand|Shoulder)\b/g, (_, s, p) => `${s === 'Left' ? 'Port' : 'Starboard'}Thing${p.length}`).replace(/\bHead\b/g, 'Knob').replace(/\bNeck\b/g, 'Stalk');
}
