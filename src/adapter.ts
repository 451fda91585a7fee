/**
 * Whether a WebGPU adapter is a software renderer (no GPU): the adapter's
 * `isFallbackAdapter` (GPUAdapterInfo, or the older GPUAdapter attribute), or
 * a vendor/architecture/description naming a CPU rasteriser (Chromium's
 * SwiftShader reports vendor "google", architecture "swiftshader"; Mesa's
 * llvmpipe/lavapipe, Microsoft's WARP / Basic Render Driver). Such an
 * adapter runs the network far slower than WebAssembly on the same CPU.
 */
export interface AdapterInfoLike {
  vendor?: string;
  architecture?: string;
  device?: string;
  description?: string;
  isFallbackAdapter?: boolean;
}

const SOFTWARE = [
  ['swiftshader', 'SwiftShader'],
  ['llvmpipe', 'llvmpipe'],
  ['lavapipe', 'lavapipe'],
  ['softpipe', 'softpipe'],
  ['basic render driver', 'Microsoft Basic Render Driver'],
  ['warp', 'WARP'],
] as const;

/** The software renderer's name ('SwiftShader', ..., or 'a fallback adapter'), or null for a hardware adapter. */
export function softwareAdapter(info: AdapterInfoLike | null | undefined, adapterIsFallback?: boolean): string | null {
  if (!info && !adapterIsFallback) return null;
  const text = [info?.vendor, info?.architecture, info?.device, info?.description].filter(Boolean).join(' ').toLowerCase();
  for (const [needle, name] of SOFTWARE) {
    if (needle === 'warp' ? /\bwarp\b/.test(text) : text.includes(needle)) return name;
  }
  if (info?.isFallbackAdapter || adapterIsFallback) return 'a fallback adapter';
  return null;
}

/** The backend line's warning for WebGPU on a software adapter. */
export function softwareWarning(name: string): string {
  return `WebGPU runs on ${name === 'a fallback adapter' ? 'a software fallback adapter' : `${name}, a software renderer`} (no GPU): predictions are far slower than with WebAssembly; untick WebGPU to use WebAssembly`;
}
