"""The progress bar of ``corrkit batch`` (tqdm, on stderr): pairs done, failed and remaining."""

from __future__ import annotations

import sys


class BatchProgress:
    """A bar over the pairs computed in this run.

    ``skipped`` (finished by an earlier run) and ``failed_before`` (failed before any work, e.g. a missing
    landmark file) are counted in the label and the failure count, not in the bar's total.
    """

    def __init__(self, total: int, enabled: bool, dashboard: str | None = None, skipped: int = 0,
                 failed_before: int = 0):
        self.total, self.done, self.failed, self.failed_before = total, 0, 0, failed_before
        self.bar = None
        if not enabled:
            return
        from tqdm import tqdm

        if dashboard:
            print(f"corrkit: Dask dashboard at {dashboard}", file=sys.stderr, flush=True)
        label = f"pairs ({skipped} already finished)" if skipped else "pairs"
        self.bar = tqdm(total=total, desc=label, unit="pair", file=sys.stderr, dynamic_ncols=True,
                        mininterval=0.5, smoothing=0.1)
        self._postfix()

    def _postfix(self) -> None:
        remaining = self.total - self.done - self.failed
        self.bar.set_postfix_str(f"done {self.done}, failed {self.failed + self.failed_before}, "
                                 f"remaining {remaining}", refresh=False)

    def update(self, ok: bool) -> None:
        """One more pair finished (``ok``) or failed."""
        if ok:
            self.done += 1
        else:
            self.failed += 1
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)

    def close(self) -> None:
        """Finish the bar (also on interruption)."""
        if self.bar is not None:
            self.bar.close()
