/** The built-in examples of a model: public/examples/<model-id>/*.json, listed at build time (vite.config.ts). */
import examples from 'virtual:examples';
import type { ExampleRef } from './sources';

/** A variant (fp16, int8) shares the examples of the model it was made from. */
export function examplesFor(modelId: string, variantOf?: string): ExampleRef[] {
  return examples[modelId] ?? (variantOf ? examples[variantOf] : undefined) ?? [];
}
