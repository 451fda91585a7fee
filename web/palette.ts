/**
 * Sample colours (pure, no three.js): a qualitative palette of ten hues that
 * stay apart from each other and from the observation's red/black, the ground
 * truth's grey and the target's orange ghost; past ten, further hues by the
 * golden angle. Each sample's left side is drawn lighter and its right side
 * darker, so the sides stay apart within one colour.
 */
import type { Side } from './skeleton';

/** 0xRRGGBB. Ten hues, at least 63 apart in RGB (0-255) from each other and 58 from those colours. */
export const SAMPLE_PALETTE = [0x1f77b4, 0xc51b7d, 0x2ca02c, 0x9467bd, 0x17becf, 0xbcbd22, 0x8c564b, 0xf781bf, 0x393b79, 0x0b5d5e] as const;

function hslToRgb(h: number, s: number, l: number): number {
  const a = s * Math.min(l, 1 - l);
  const f = (n: number) => {
    const k = (n + h * 12) % 12;
    return Math.round(255 * (l - a * Math.max(-1, Math.min(k - 3, 9 - k, 1))));
  };
  return (f(0) << 16) | (f(8) << 8) | f(4);
}

function rgbToHsl(c: number): [number, number, number] {
  const r = ((c >> 16) & 255) / 255, g = ((c >> 8) & 255) / 255, b = (c & 255) / 255;
  const max = Math.max(r, g, b), min = Math.min(r, g, b);
  const l = (max + min) / 2;
  if (max === min) return [0, 0, l];
  const d = max - min;
  const s = l > 0.5 ? d / (2 - max - min) : d / (max + min);
  const h = max === r ? (g - b) / d + (g < b ? 6 : 0) : max === g ? (b - r) / d + 2 : (r - g) / d + 4;
  return [h / 6, s, l];
}

/** The base colour of sample k (0-based). */
export function sampleColor(k: number): number {
  if (k < SAMPLE_PALETTE.length) return SAMPLE_PALETTE[k];
  return hslToRgb((0.07 + k * 0.381966) % 1, 0.62, 0.45 + 0.1 * ((k >> 1) % 2));
}

/** The colour of one side of a sample: left lighter, right darker, centre the base colour. */
export function sideShade(c: number, side: Side): number {
  if (side === 'centre') return c;
  const [h, s, l] = rgbToHsl(c);
  return side === 'left' ? hslToRgb(h, s, Math.min(0.88, l + 0.16)) : hslToRgb(h, s, Math.max(0.12, l - 0.17));
}

/** Relative luminance-ish lightness (0..1) of 0xRRGGBB, for the tests. */
export function lightness(c: number): number {
  return rgbToHsl(c)[2];
}
