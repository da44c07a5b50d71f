"""What the benchmark scripts share: options, timing, output and the test references they reuse.

A script starts with this module, before NumPy and JAX, because some options must act before those
libraries start their thread pools or clients (they size them when they start)::

    from _common import apply_cores_option

    CORES = apply_cores_option()  # before NumPy and JAX start their threads

    import jax  # noqa: E402
    ...
    from _common import benchmark_parser, describe, median_time, print_result  # noqa: E402

This module imports neither NumPy nor JAX itself: :func:`median_time`, :func:`dumps` and
:func:`format_table` are those of :mod:`jaxctl._internal.report` (one implementation), re-exported
on first use, so that importing them before :func:`apply_cores_option` has run cannot happen by
accident at the top of a script.

The API:

- options: :func:`benchmark_parser` (the script's parser with the shared ``--repeats``, ``--json``,
  and where used ``--cores`` and ``--keep-memory``, in a group of their own), :func:`apply_cores_option`
  and :func:`add_cores_argument` (``--cores``), :func:`apply_keep_memory` (``--keep-memory``),
  :func:`early_option` (an option's value read from ``sys.argv`` before argparse runs, for options
  that must act before JAX starts), :func:`limit_blas_threads`;
- timing: :func:`median_time` (one function, ``repeats`` calls in a row) and
  :func:`interleaved_medians` (several functions timed in turn each round);
- output: :func:`print_result` (``--json``: the figures as one JSON object, :func:`dumps`; otherwise
  a text table, :func:`format_table`), :func:`describe` (the cores, and the memory setting, in words
  for a title), :func:`progress` (a progress line on stderr, so that stdout stays the table or JSON);

``--cores 1``: run a benchmark, jaxctl and its baseline alike, on one CPU core. Call
:func:`apply_cores_option` at the top of the script, before NumPy and JAX are imported: it reads
``--cores`` from ``sys.argv`` itself, because argparse runs too late; the script's parser still
declares the option (``benchmark_parser(..., cores=True)``) so that ``--help`` shows it and argparse
accepts it. Why: on the 2-core machines of this project, the small batched kernels of jaxctl run up to
2x slower on two cores (XLA:CPU's intra-op threads) than on one pinned core, and NumPy's loops of small
SVDs slow down too (measured December 2026: the rank-2 low-rank filter 0.19-0.21 s against 0.11 s,
its NumPy loop 1.8-2.6 s against 1.5-1.6 s; the four-tank QP batch 312 against 192 us per QP, while
the OSQP loop stays at 1.3-1.5 ms). With ``--cores 1`` both sides get one core: the like-for-like
figure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # at run time imported on first use (see __getattr__): they import NumPy
    from jaxctl._internal.report import dumps, format_table, median_time

__all__ = [
    "CHOICES",
    "add_cores_argument",
    "apply_cores_option",
    "apply_keep_memory",
    "benchmark_parser",
    "describe",
    "dumps",
    "early_option",
    "format_table",
    "interleaved_medians",
    "limit_blas_threads",
    "median_time",
    "print_result",
    "progress",
]

CHOICES = ("1", "all")
"""Values of ``--cores``."""

BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

KEEP_MEMORY_HELP = (
    "glibc malloc keeps freed memory (jaxctl.keep_freed_memory) for the whole run: repeated calls stop "
    "page-faulting"
)


_REPORT = ("dumps", "format_table", "median_time")


def __getattr__(name: str) -> Any:
    """``median_time``, ``dumps``, ``format_table``: :mod:`jaxctl._internal.report`'s, imported on use."""
    if name in _REPORT:
        from jaxctl._internal import report

        return getattr(report, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --- options ------------------------------------------------------------------------------------


def early_option(name: str, default: str, argv: Sequence[str] | None = None) -> str:
    """The value of option ``name`` in ``argv`` (``sys.argv``), read before argparse runs.

    For options that must act before NumPy or JAX start; write them in full (``--cores 1`` or
    ``--cores=1``). The script's parser declares them too, for ``--help`` and to accept them.
    """
    argv = list(sys.argv if argv is None else argv)
    value = default
    for i, arg in enumerate(argv):
        if arg == name and i + 1 < len(argv):
            value = argv[i + 1]
        elif arg.startswith(name + "="):
            value = arg[len(name) + 1 :]
    return value


def limit_blas_threads(override: bool = True) -> None:
    """One thread for OpenBLAS/OpenMP/MKL (``override=False``: only where the variable is unset).

    Acts only if called before NumPy is imported.
    """
    for var in BLAS_THREAD_VARS:
        if override:
            os.environ[var] = "1"
        else:
            os.environ.setdefault(var, "1")


def apply_cores_option(argv: Sequence[str] | None = None) -> str:
    """Pin the process to one core if ``--cores 1`` is in ``argv``; return the choice (``"1"``/``"all"``).

    Call it before NumPy and JAX are imported (see the module doc).
    """
    cores = early_option("--cores", "all", argv)
    if cores not in CHOICES:
        raise SystemExit(f"--cores must be one of {CHOICES}, got {cores!r}")
    if cores == "1":
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
        limit_blas_threads()
    return cores


def add_cores_argument(parser) -> None:
    """Declare ``--cores`` on an argparse parser (:func:`apply_cores_option` applies the value)."""
    parser.add_argument(
        "--cores",
        choices=CHOICES,
        default="all",
        help="'1': pin the whole run (jaxctl and the baseline) to one CPU core",
    )


def apply_keep_memory(argv: Sequence[str] | None = None) -> bool:
    """If ``--keep-memory`` is in ``argv`` (``sys.argv``), make glibc's malloc keep freed memory.

    Returns whether it is kept (:func:`jaxctl.keep_freed_memory`; False where it is not glibc). Call it
    at import time, before the first large arrays, after :func:`apply_cores_option`.
    """
    if "--keep-memory" not in (sys.argv if argv is None else argv):
        return False
    from jaxctl import keep_freed_memory

    return bool(keep_freed_memory())


def benchmark_parser(
    doc: str,
    *,
    repeats: int | None = 3,
    repeats_help: str = "timed calls of each row (median)",
    cores: bool = False,
    keep_memory: bool = False,
) -> argparse.ArgumentParser:
    """The script's parser (``doc``'s first line as description) with the shared options.

    ``--json`` always; ``--repeats`` (default ``repeats``; ``None``: no such option); ``--cores`` and
    ``--keep-memory`` where asked for (applied at import time by :func:`apply_cores_option` and
    :func:`apply_keep_memory`). They form a group of their own in ``--help``.
    """
    parser = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    group = parser.add_argument_group("shared benchmark options")
    if repeats is not None:
        group.add_argument("--repeats", type=int, default=repeats, help=repeats_help)
    group.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    if cores:
        add_cores_argument(group)
    if keep_memory:
        group.add_argument("--keep-memory", action="store_true", help=KEEP_MEMORY_HELP)
    return parser


# --- timing -------------------------------------------------------------------------------------


def interleaved_medians(fns: dict[str, Callable[[], Any]], repeats: int) -> dict[str, float]:
    """Median wall time in seconds of each of ``fns`` (compiled), timed in turn ``repeats`` rounds.

    Interleaving keeps the ratios fair when the load on a shared machine drifts during the run;
    :func:`median_time` times one function ``repeats`` times in a row.
    """
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


# --- output -------------------------------------------------------------------------------------


def describe(cores: str, keep_memory: bool = False) -> str:
    """Words for the table title: the cores (``--cores``) and, if kept, the freed memory."""
    words = "one pinned core" if cores == "1" else f"{len(os.sched_getaffinity(0))} cores"
    return words + (", freed memory kept (glibc malloc)" if keep_memory else "")


def progress(message: str, quiet: bool = False) -> None:
    """A progress line on stderr (stdout is the table or the JSON object); nothing if ``quiet``."""
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def print_result(
    as_json: bool, figures: Any, headers: Sequence[str], rows: Sequence[Sequence[Any]], title: str = ""
) -> int:
    """Print ``figures`` as one JSON object (``as_json``) or ``rows`` as a text table; return 0."""
    from jaxctl._internal.report import dumps, format_table

    print(dumps(figures) if as_json else format_table(headers, rows, title))
    return 0
