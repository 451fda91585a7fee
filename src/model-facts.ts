/**
 * What the model list says about each file, from its manifest only: the
 * file's size (`bytes`) and its ADE against a reference model (the index's
 * default, or for another dataset the first model listed for it), on the
 * manifests' measured metric rows. Two rows compare only when they were
 * measured the same way (sampler, grid, steps, samples, windows, every,
 * pipeline, x0 clip); the row at the model's own default settings is
 * preferred, then the app's pipeline ('ts'), then the most windows. Nothing
 * here is hard-coded per model.
 */
import type { Manifest, MetricRow } from './manifest';

const PROTOCOL = ['sampler', 'grid', 'steps', 'samples', 'windows', 'every', 'pipeline', 'x0_clip'] as const;

function protocolKey(r: MetricRow): string {
  return PROTOCOL.map((k) => {
    const v = r[k];
    if (v === undefined || v === null) return k === 'grid' ? 'uniform' : k === 'pipeline' ? 'python' : '-';
    return String(v);
  }).join('|');
}

export interface AdeComparison {
  ade: number;
  refAde: number;
  /** ade / refAde - 1. */
  delta: number;
  row: MetricRow;
}

/** The ADE of `m` and of `ref` on the same protocol, or null when no row of one matches a row of the other. */
export function compareAde(m: Manifest, ref: Manifest): AdeComparison | null {
  const refRows = new Map<string, MetricRow>();
  for (const r of ref.metrics ?? []) if (Number.isFinite(r.ADE) && r.ADE > 0) refRows.set(protocolKey(r), r);
  const atDefaults = (r: MetricRow) => r.steps === m.default_steps && r.sampler === m.default_sampler && (r.grid ?? 'uniform') === (m.default_grid ?? 'uniform');
  const rows = (m.metrics ?? []).filter((r) => Number.isFinite(r.ADE) && refRows.has(protocolKey(r)));
  if (!rows.length) return null;
  rows.sort((a, b) => Number(atDefaults(b)) - Number(atDefaults(a)) || Number(b.pipeline === 'ts') - Number(a.pipeline === 'ts') || b.windows - a.windows);
  const row = rows[0];
  const refAde = refRows.get(protocolKey(row))!.ADE;
  return { ade: row.ADE, refAde, delta: row.ADE / refAde - 1, row };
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
