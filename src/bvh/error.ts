/**
 * BvhError: the one error type the BVH module throws for bad input (a malformed
 * file, a skeleton that cannot be mapped, an invalid motion to write). When the
 * problem is at a place in a file, `line` holds its 1-based line number and the
 * message starts with "line N: ".
 */
export class BvhError extends Error {
  /** 1-based line number in the BVH text, when the error is tied to one. */
  readonly line?: number;

  constructor(message: string, line?: number) {
    super(line === undefined ? message : `line ${line}: ${message}`);
    this.name = 'BvhError';
    this.line = line;
  }
}
