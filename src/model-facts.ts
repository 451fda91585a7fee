/**
 * What the model list says about each file, from its manifest only: the
 * file's size (`bytes`) and its ADE against a reference model (the index's
 * default, or for another dataset the first model listed for it), on the
 * manifests' measured metric rows. Two rows compare only when they were
 * measured on the same windows the same way (samples, windows, every, first,
 * pipeline); first choice, each model at its own default settings (sampler,
 * grid, steps, x0 clip, rigid, conditioning: what a user of each gets, so a distilled
 * student at 2 steps compares with its teacher at 8), else the same settings
 * for both, preferring the row nearest the model's defaults; then the app's pipeline ('ts'), then the
 * most windows. Nothing
 * here is hard-coded per model.
 */
import type { Manifest, MetricRow } from './manifest';

const PROTOCOL = ['samples', 'windows', 'every', 'first', 'pipeline'] as const;
const SETTINGS = ['sampler', 'grid', 'steps', 'x0_clip', 'rigid', 'mod_test', 'cond_per'] as const;
const ABSENT: Record<string, string> = { grid: 'uniform', pipeline: 'python', rigid: 'off', first: '0' };

function keyOf(r: MetricRow, keys: readonly string[]): string {
  return keys.map((k) => {
    const v = r[k];
    return v === undefined || v === null ? ABSENT[k] ?? '-' : String(v);
  }).join('|');
}

/** A row with its conditioning spelt out: rows without the keys (made before cond_per) used the manifest's mod_test, per window. */
function conditioned(m: Manifest, r: MetricRow): MetricRow {
  return { ...r, mod_test: r.mod_test ?? m.mod_test, cond_per: r.cond_per ?? 'window' };
}

/** How many of the row's settings are the manifest's own defaults (all of them: SETTINGS.length). */
function defaultsMatched(m: Manifest, r: MetricRow): number {
  const d = { sampler: m.default_sampler, grid: m.default_grid, steps: m.default_steps, x0_clip: m.x0_clip, rigid: m.rigid, mod_test: m.mod_test, cond_per: m.cond_per ?? 'window' } as unknown as MetricRow;
  return SETTINGS.filter((k) => keyOf(r, [k]) === keyOf(d, [k])).length;
}

const atDefaults = (m: Manifest, r: MetricRow) => defaultsMatched(m, r) === SETTINGS.length;

export interface AdeComparison {
  ade: number;
  refAde: number;
  /** ade / refAde - 1. */
  delta: number;
  row: MetricRow;
  refRow: MetricRow;
}

/** The ADE of `m` and of `ref` on the same windows and protocol, or null when no row of one matches a row of the other. */
export function compareAde(m: Manifest, ref: Manifest): AdeComparison | null {
  const ok = (r: MetricRow) => Number.isFinite(r.ADE) && r.ADE > 0;
  const refAtDefaults = new Map<string, MetricRow>();
  const refSame = new Map<string, MetricRow>();
  for (const r of (ref.metrics ?? []).filter(ok).map((x) => conditioned(ref, x))) {
    if (atDefaults(ref, r)) refAtDefaults.set(keyOf(r, PROTOCOL), r);
    refSame.set(keyOf(r, [...PROTOCOL, ...SETTINGS]), r);
  }
  const pairs: { row: MetricRow; refRow: MetricRow; rank: number }[] = [];
  for (const r of (m.metrics ?? []).filter(ok).map((x) => conditioned(m, x))) {
    const both = atDefaults(m, r) ? refAtDefaults.get(keyOf(r, PROTOCOL)) : undefined;
    if (both) pairs.push({ row: r, refRow: both, rank: 0 });
    const same = refSame.get(keyOf(r, [...PROTOCOL, ...SETTINGS]));
    if (same) pairs.push({ row: r, refRow: same, rank: 1 });
  }
  if (!pairs.length) return null;
  pairs.sort((a, b) => a.rank - b.rank || defaultsMatched(m, b.row) - defaultsMatched(m, a.row) || Number(b.row.pipeline === 'ts') - Number(a.row.pipeline === 'ts') || b.row.windows - a.row.windows);
  const { row, refRow } = pairs[0];
  return { ade: row.ADE, refAde: refRow.ADE, delta: row.ADE / refRow.ADE - 1, row, refRow };
}

/** "8.2 MB" (decimal megabytes). */
export function sizeMB(bytes: number): string {
  return `${(bytes / 1e6).toFixed(1)} MB`;
}

/** The reference each model is compared with: the default model for its dataset, else the first model listed for that dataset. */
export function referenceOf(models: Manifest[], defaultId: string | null): Map<string, Manifest> {
  const byDataset = new Map<string, Manifest>();
  const def = models.find((m) => m.id === defaultId);
  if (def) byDataset.set(def.dataset, def);
  for (const m of models) if (!byDataset.has(m.dataset)) byDataset.set(m.dataset, m);
  return new Map(models.map((m) => [m.id, byDataset.get(m.dataset)!]));
}

/**
 * The facts shown after a model's name: "8.2 MB · default", "4.0 MB · ADE +6.3% vs default"
 * (another dataset's models: "vs <reference id>"), "ADE not measured" when no row compares.
 */
export function modelFacts(m: Manifest, ref: Manifest, defaultId: string | null): string {
  const size = sizeMB(m.bytes);
  if (m.id === ref.id) return m.id === defaultId ? `${size} · default` : `${size} · reference for ${m.dataset}`;
  const c = compareAde(m, ref);
  const vs = ref.id === defaultId ? 'default' : ref.id;
  if (!c) return `${size} · ADE not measured against ${vs}`;
  const pct = c.delta * 100;
  return `${size} · ADE ${pct >= 0 ? '+' : '−'}${Math.abs(pct).toFixed(1)}% vs ${vs}`;
}
