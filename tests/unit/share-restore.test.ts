/** web/share.ts restoreShared: a decoded link's settings replace the model's defaults, grid included. */
import { describe, expect, it } from 'vitest';
import { decodeShare, encodeShare } from '../../src/share/codec';
import { restoreShared } from '../../web/share';
import { tinyManifest } from './fixtures';
import { synthView } from './share-synth';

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
});
