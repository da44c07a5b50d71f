"""A minimal text progress bar on stderr (no dependency)."""

from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress(total, "label") as bar: bar.update(n)`` prints ``label  42% |####  | 420/1000``."""

    def __init__(self, total: int, label: str = "", enabled: bool = True, width: int = 30):
        self.total, self.label, self.enabled, self.width = max(int(total), 1), label, enabled, width
        self.done = 0
        self.start = time.perf_counter()

    def __enter__(self) -> Progress:
        self._draw()
        return self

    def update(self, n: int) -> None:
        self.done = min(self.total, self.done + int(n))
        self._draw()

    def __exit__(self, *exc) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()

    def _draw(self) -> None:
        if not self.enabled:
            return
        frac = self.done / self.total
        bar = "#" * int(round(frac * self.width))
        elapsed = time.perf_counter() - self.start
        eta_text = f"{elapsed / frac - elapsed:5.1f}s" if frac > 0 else "    ?"
        sys.stderr.write(
            f"\r{self.label} {100 * frac:3.0f}% |{bar:<{self.width}}| {self.done}/{self.total}"
            f" [{elapsed:5.1f}s elapsed, {eta_text} left]"
        )
        sys.stderr.flush()
