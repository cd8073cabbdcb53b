"""Progress bars (tqdm) on stderr for the long operations of ``hosm bag``: only on a terminal.

A bar appears once an operation has run for ``delay`` seconds (short ones stay silent), is
redrawn at most every ``min_interval`` seconds, and never shows in a pipe, a log file or CI,
so that output captured there stays what the command prints.
"""

from __future__ import annotations

import sys
from types import TracebackType

from tqdm import tqdm


class Progress:
    """``progress(done, total)``: the callback the bag readers take, drawn as a tqdm bar."""

    def __init__(self, label: str, stream=None, min_interval: float = 0.1, delay: float = 1.0,
                 unit: str = 'msg'):
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.min_interval = min_interval
        self.delay = delay
        self.unit = unit
        self._bar: tqdm | None = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        if self._bar is None:
            self._bar = tqdm(total=total, desc=self.label, file=self.stream, mininterval=self.min_interval,
                             delay=self.delay, unit=self.unit, leave=True)
        if total != self._bar.total:
            self._bar.total = total
        self._bar.update(min(done, total) - self._bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        """End the bar (a bar that never appeared leaves nothing behind)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()
