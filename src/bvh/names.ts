/**
 * Joint-name conventions. A name is normalised (namespace before the last ':'
 * or '|' dropped, e.g. "mixamorig:"; lower case; separators removed; prefixes
 * "mixamorig", "bip01"/"bip001", "character1" dropped), then split into a side
 * (left/right as a word, or a single l/r before or after a known limb word)
 * and a base word, which names a body part:
 *
 *   hip      upleg upperleg thigh thighbend femur hip    (CMU/Mixamo LeftUpLeg, Biped L Thigh, lThigh, lhip)
 *   knee     knee lowerleg lowleg shin calf tibia leg     (CMU LeftLeg, Biped L Calf, lShin, lknee)
 *   ankle    ankle foot                                   (CMU LeftFoot, Biped L Foot, lankle)
 *   toe      toebase toe toes ball
 *   collar   clavicle collar
 *   shoulder upperarm uparm arm shldr shldrbend humerus shoulder  (CMU LeftArm, Biped L UpperArm, lShldr, l_shoulder)
 *   elbow    forearm forearmbend lowerarm lowarm elbow radius     (CMU LeftForeArm, Biped L Forearm)
 *   wrist    wrist hand
 *
 * Lists are in priority order: in CMU/Mixamo files "LeftShoulder" is the
 * clavicle and "LeftArm" the shoulder joint, so "arm" wins over "shoulder".
 * Central (side-less) words: pelvis (hips hip pelvis root), spine, thorax,
 * neck, head, head top (headtop headtopend headnub headend ... ; End Sites are
 * named "<parent>_end", so CMU's head End Site is "Head_end").
 */

export type Side = 'l' | 'r';
export type LimbPart = 'hip' | 'knee' | 'ankle' | 'toe' | 'collar' | 'shoulder' | 'elbow' | 'wrist';
export type CentralPart = 'pelvis' | 'spine' | 'thorax' | 'neck' | 'head' | 'headtop';

export const LIMB_BASES: Readonly<Record<LimbPart, readonly string[]>> = {
  hip: ['upleg', 'upperleg', 'thigh', 'thighbend', 'femur', 'hip'],
  knee: ['knee', 'lowerleg', 'lowleg', 'shin', 'calf', 'tibia', 'leg'],
  ankle: ['ankle', 'foot'],
  toe: ['toebase', 'toe', 'toes', 'ball'],
  collar: ['clavicle', 'collar'],
  shoulder: ['upperarm', 'uparm', 'arm', 'shldr', 'shldrbend', 'humerus', 'shoulder'],
  elbow: ['forearm', 'forearmbend', 'lowerarm', 'lowarm', 'elbow', 'radius'],
  wrist: ['wrist', 'hand'],
};

export const CENTRAL_BASES: Readonly<Record<CentralPart, readonly string[]>> = {
  pelvis: ['hips', 'hip', 'pelvis', 'root'],
  spine: ['spine', 'spine1', 'abdomen', 'torso', 'belly', 'midspine', 'spinemid', 'waist'],
  thorax: ['thorax', 'chest', 'upperchest', 'neckbase', 'spineshoulder', 'spine2', 'spine3', 'upperback'],
  neck: ['neck', 'nose', 'neck1', 'upperneck'],
  head: ['head'],
  headtop: ['headtop', 'headtopend', 'headnub', 'headend', 'headsite', 'headtip', 'topofhead', 'headtopendend'],
};

const LIMB_PARTS = Object.keys(LIMB_BASES) as LimbPart[];
const CENTRAL_PARTS = Object.keys(CENTRAL_BASES) as CentralPart[];

export interface NameInfo {
  /** Normalised name. */
  norm: string;
  side: Side | null;
  /** The name without its side. */
  base: string;
}

/** Lower case, no namespace, no separators, no rig prefix. */
export function normalizeName(name: string): string {
  let s = name.trim();
  const cut = Math.max(s.lastIndexOf(':'), s.lastIndexOf('|'));
  if (cut >= 0 && cut < s.length - 1) s = s.slice(cut + 1);
  s = s.toLowerCase().replace(/[^a-z0-9]/g, '');
  const stripped = s.replace(/^(?:mixamorig\d*|bip\d+|character\d+)/, '');
  return stripped || s;
}

function limbPartOf(base: string): LimbPart | null {
  for (const p of LIMB_PARTS) if (LIMB_BASES[p].includes(base)) return p;
  return null;
}

/** Normalises a name and splits off its side. */
export function nameInfo(name: string): NameInfo {
  const norm = normalizeName(name);
  for (const [word, side] of [['left', 'l'], ['right', 'r']] as const) {
    if (norm.length > word.length && norm.startsWith(word)) return { norm, side, base: norm.slice(word.length) };
    if (norm.length > word.length && norm.endsWith(word)) return { norm, side, base: norm.slice(0, -word.length) };
  }
  const first = norm[0], last = norm[norm.length - 1];
  if ((first === 'l' || first === 'r') && limbPartOf(norm.slice(1))) return { norm, side: first, base: norm.slice(1) };
  if ((last === 'l' || last === 'r') && limbPartOf(norm.slice(0, -1))) return { norm, side: last, base: norm.slice(0, -1) };
  return { norm, side: null, base: norm };
}

export type JointClass = { kind: 'limb'; side: Side; part: LimbPart } | { kind: 'central'; part: CentralPart };

/** What body part a (model) joint name denotes, or null. */
export function classifyJoint(name: string): JointClass | null {
  const info = nameInfo(name);
  if (info.side) {
    const part = limbPartOf(info.base);
    return part ? { kind: 'limb', side: info.side, part } : null;
  }
  for (const p of CENTRAL_PARTS) if (CENTRAL_BASES[p].includes(info.base)) return { kind: 'central', part: p };
  return null;
}

/** Index of the joint for a limb part on one side, by priority of base words; -1 if none. */
export function findLimb(infos: NameInfo[], side: Side, part: LimbPart, skip: (i: number) => boolean = () => false): number {
  for (const base of LIMB_BASES[part]) {
    const i = infos.findIndex((n, k) => n.side === side && n.base === base && !skip(k));
    if (i >= 0) return i;
  }
  return -1;
}

/** Index of the first side-less joint whose base is in `bases` (by priority); -1 if none. */
export function findCentral(infos: NameInfo[], bases: readonly string[], skip: (i: number) => boolean = () => false): number {
  for (const base of bases) {
    const i = infos.findIndex((n, k) => n.side === null && n.base === base && !skip(k));
    if (i >= 0) return i;
  }
  return -1;
}
