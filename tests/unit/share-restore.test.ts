/** web/share.ts restoreShared: a decoded link's settings replace the model's defaults, grid included; control's held parts as the link says. */
import { describe, expect, it } from 'vitest';
import { dctInverse, makeDct } from '../../src/dct';
import { decodeShare, encodeShare } from '../../src/share/codec';
import { restoreShared, sharedViewOf } from '../../web/share';
import type { AppState } from '../../web/state';
import { tinyManifest } from './fixtures';
import { dimsOf, synthView } from './share-synth';

describe('restoreShared', () => {
  // a model whose default is the linear grid (like the shipped H36M model)
  const man = { ...tinyManifest(), default_grid: 'linear' as const, default_steps: 12 };

  it('restores an old (uniform) link as uniform on a model whose default grid is linear', () => {
    const old = decodeShare(encodeShare({ ...synthView(man, { K: 2, seed: 3 }), steps: 20 }, man), man);
    expect(old.grid).toBeUndefined();
    const r = restoreShared(old, man);
    expect(r.settings.grid).toBe('uniform');
    expect(r.settings.steps).toBe(20);
    expect(r.track.samples?.grid).toBe('uniform');
  });

  it('keeps a linear link linear with its step count', () => {
    const v = decodeShare(encodeShare({ ...synthView(man, { K: 2, seed: 4 }), grid: 'linear', steps: 12 }, man), man);
    const r = restoreShared(v, man);
    expect([r.settings.grid, r.settings.steps, r.track.samples?.grid, r.track.samples?.steps]).toEqual(['linear', 12, 'linear', 12]);
  });

  it('control: a heldExact link shows the held parts as its reference, an older one as its spectra; sharing again keeps which', () => {
    const { H, N, L, C } = dimsOf(man);
    const view = synthView(man, { K: 2, mode: 'control', seed: 5 });
    const held = view.parts!.flatMap((p) => man.groups[p]);
    const spans = dctInverse(makeDct(N, L), decodeShare(encodeShare(view, man), man).spectra, C, 2);
    for (const exact of [true, false]) {
      const v = decodeShare(encodeShare({ ...view, ...(exact ? { heldExact: true } : {}) }, man), man);
      const r = restoreShared(v, man);
      const motion = r.track.samples!.motion;
      let toRef = 0, toSpan = 0;
      for (let k = 0; k < 2; k++) for (let f = H; f < N; f++) for (const j of held) for (let d = 0; d < 3; d++) {
        const i = (k * N + f) * C + 3 * j + d;
        toRef = Math.max(toRef, Math.abs(motion[i] - v.reference![f * C + 3 * j + d]));
        toSpan = Math.max(toSpan, Math.abs(motion[i] - spans[i]));
      }
      if (exact) expect(toRef).toBe(0);
      else expect([toSpan, toRef > 1e-4]).toEqual([0, true]);
      expect(!!r.track.samples!.heldExact).toBe(exact);
      const again = sharedViewOf({ manifest: man, track: r.track } as unknown as AppState);
      expect(typeof again === 'string' ? again : !!again.heldExact).toBe(exact);
    }
  });
});

