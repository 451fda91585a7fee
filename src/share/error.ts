/** The one error type the share-link decoder throws. */

export type ShareErrorCode = 'empty' | 'format' | 'version' | 'too-large' | 'truncated' | 'corrupt' | 'model' | 'invalid';

export class ShareError extends Error {
  readonly code: ShareErrorCode;
  constructor(code: ShareErrorCode, message: string) {
    super(message);
    this.name = 'ShareError';
    this.code = code;
  }
}

export function isShareError(e: unknown): e is ShareError {
  return e instanceof ShareError;
}
