/** BVH in and out for the CLI, through the core importer/exporter in src/bvh. */
import type { Manifest } from '../manifest';
import type { PositionsClip } from '../motion-json';

export function importBvhClip(_text: string, _manifest: Manifest, source: string): PositionsClip {
  throw new Error(`${source}: BVH import is not wired yet`);
}

export function exportBvh(_frames: number[][][], _manifest: Manifest): string {
  throw new Error('BVH export is not wired yet');
}
