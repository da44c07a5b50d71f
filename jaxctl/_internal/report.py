"""Plain-text tables and JSON output for studies, the demo and benchmarks."""

from __future__ import annotations

import json
import math
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["dumps", "format_table", "median_time", "to_jsonable"]


def _cell(v: Any) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    if math.isnan(v) or math.isinf(v):
        return str(v)
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
        return f"{v:.3e}"
    return f"{v:.4g}"


def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], title: str = "") -> str:
    """Render ``rows`` under ``headers`` as an aligned text table (numbers to 4 significant digits)."""
    cells = [[_cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(headers)]
    line = "  ".join("-" * w for w in widths)
    out = [title] if title else []
    out.append("  ".join(h.ljust(w) for h, w in zip(headers, widths)))
    out.append(line)
    text = [isinstance(v, str) for v in rows[0]] if rows else []  # text left, numbers right
    out += ["  ".join(c.ljust(w) if t else c.rjust(w) for c, w, t in zip(r, widths, text)) for r in cells]
    return "\n".join(out)


def to_jsonable(obj: Any) -> Any:
    """Convert NumPy/JAX scalars and arrays inside ``obj`` to plain JSON types; non-finite numbers
    (inf, -inf, nan) become ``None`` (JSON ``null``)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, str) or obj is None or isinstance(obj, bool):
        return obj
    arr = np.asarray(obj)
    if arr.ndim:
        return [to_jsonable(v) for v in arr]
    v = arr.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def dumps(obj: Any) -> str:
    """Strict JSON text of ``obj`` (see :func:`to_jsonable`): numbers or ``null``, never ``Infinity``,
    ``NaN`` or the strings ``"inf"``/``"nan"``."""
    return json.dumps(to_jsonable(obj), indent=2, allow_nan=False)


def median_time(fn: Callable[[], Any], repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn`` in seconds (call it once before, to compile)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)
