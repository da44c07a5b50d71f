"""The ``jaxctl`` command line: ``jaxctl demo``, ``jaxctl reproduce STUDY`` (``--list``).

Results go to stdout (the table, or with ``--json`` one JSON object and nothing else); progress goes to
stderr unless ``--quiet``. Bad arguments exit with code 2 and argparse's message naming the option.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from pathlib import Path


def _enable_x64() -> None:
    import jax

    jax.config.update("jax_enable_x64", True)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _out_dir(text: str) -> str:
    """A folder that exists or can be made: not empty, and no part of it an existing file."""
    if not text:
        raise argparse.ArgumentTypeError("must name a folder, got ''")
    path = Path(text)
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                raise argparse.ArgumentTypeError(f"{str(p)!r} is a file, not a folder")
            break
    return text


def _study_name(text: str) -> str:
    from .studies import STUDIES

    if text not in STUDIES:
        known = ", ".join(sorted(STUDIES))
        raise argparse.ArgumentTypeError(
            f"unknown study {text!r} (known: {known}); `jaxctl reproduce --list` shows the studies"
        )
    return text


def _show(result, as_json: bool) -> None:
    """Print a :class:`~jaxctl.studies.StudyResult`: its JSON, or its table and plot paths."""
    if as_json:
        print(result.to_json())
        return
    print(result.table)
    for path in result.plots:
        print(f"\nplot: {path}")


def _run_study(run, args: argparse.Namespace, label: str, **kwargs):
    """``run(out=..., progress=..., **kwargs)`` with anything it prints sent to stderr (stdout stays
    the result's alone)."""
    _enable_x64()
    progress = not args.quiet
    if progress:
        print(
            f"[jaxctl] {label}: started (progress on stderr, --quiet hides it)", file=sys.stderr, flush=True
        )
    with contextlib.redirect_stdout(sys.stderr):
        return run(out=args.out, progress=progress, **kwargs)


def _demo(args: argparse.Namespace) -> int:
    from .studies import demo

    _show(_run_study(demo.run, args, "demo", scenarios=args.scenarios), args.json)
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from .studies import STUDIES

    if args.list or args.study is None:
        if not STUDIES:
            print("no case studies are implemented yet")
        for name, (summary, _) in sorted(STUDIES.items()):
            print(f"{name:12s} {summary}")
        return 0
    module, function = STUDIES[args.study][1].split(":")
    run = getattr(importlib.import_module(module), function)
    _show(_run_study(run, args, f"reproduce {args.study}"), args.json)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="jaxctl", description="Differentiable control kernels in JAX: demo and case studies."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="LQR vs PID vs open loop over many disturbance scenarios")
    demo.add_argument("--scenarios", type=_positive_int, default=1000, help="number of scenarios (1000)")
    reproduce = sub.add_parser("reproduce", help="reproduce a case study's results")
    reproduce.add_argument("study", nargs="?", type=_study_name, help="study name (see --list)")
    reproduce.add_argument("--list", action="store_true", help="list the case studies")
    for p in (demo, reproduce):
        p.add_argument("--out", type=_out_dir, default="jaxctl-out", help="folder for plots (./jaxctl-out)")
        p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
        p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    demo.set_defaults(handler=_demo)
    reproduce.set_defaults(handler=_reproduce)
    args = parser.parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
