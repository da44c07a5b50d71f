"""The ``jaxctl`` command line: ``jaxctl demo``, ``jaxctl reproduce STUDY`` (``--list``)."""

from __future__ import annotations

import argparse
import importlib
import sys

from ._internal.report import dumps


def _enable_x64() -> None:
    import jax

    jax.config.update("jax_enable_x64", True)


def _demo(args: argparse.Namespace) -> int:
    _enable_x64()
    from .studies import demo

    figures = demo.run(scenarios=args.scenarios, out=args.out, progress=not args.json)
    if args.json:
        print(dumps({k: v for k, v in figures.items() if k != "table"}))
    else:
        print(figures["table"])
        print(f"\nplot: {figures['plot']}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from .studies import STUDIES

    if args.list or args.study is None:
        if not STUDIES:
            print("no case studies are implemented yet")
        for name, (summary, _) in sorted(STUDIES.items()):
            print(f"{name:12s} {summary}")
        return 0
    if args.study not in STUDIES:
        print(
            f"unknown study {args.study!r}; `jaxctl reproduce --list` shows the studies",
            file=sys.stderr,
        )
        return 2
    _enable_x64()
    module, function = STUDIES[args.study][1].split(":")
    figures = getattr(importlib.import_module(module), function)(out=args.out, progress=not args.json)
    if args.json:
        print(dumps({k: v for k, v in figures.items() if k != "table"}))
    else:
        print(figures["table"])
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="jaxctl", description="Differentiable control kernels in JAX: demo and case studies."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="LQR vs PID vs open loop over many disturbance scenarios")
    demo.add_argument("--scenarios", type=int, default=1000, help="number of scenarios (1000)")
    reproduce = sub.add_parser("reproduce", help="reproduce a case study's results")
    reproduce.add_argument("study", nargs="?", help="study name (see --list)")
    reproduce.add_argument("--list", action="store_true", help="list the case studies")
    for p in (demo, reproduce):
        p.add_argument("--out", default="jaxctl-out", help="folder for plots (./jaxctl-out)")
        p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    demo.set_defaults(handler=_demo)
    reproduce.set_defaults(handler=_reproduce)
    args = parser.parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
