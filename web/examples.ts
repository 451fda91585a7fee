/** The built-in examples of a model: public/examples/<model-id>/*.json, listed at build time (vite.config.ts). */
import examples from 'virtual:examples';
import type { ExampleRef } from './sources';

export function examplesFor(modelId: string): ExampleRef[] {
  return examples[modelId] ?? [];
}
