"""``skybake report``: the error-vs-run-time report, or ``--stability``, from the command line.

:func:`register` adds the subcommand to ``skybake`` (skybake.core.cli calls it
when this package is installed). Importing this module costs only argparse:
the models, numpy and Pillow load when the command runs.

Outputs (atomic writes) in ``--out`` (default ``docs/`` of the repository):
``report.md``, ``report.csv`` and ``error_vs_time.png``
(:func:`skybake.evaluation.writers.write_report`), or ``stability.md`` with
``--stability``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_arguments", "register", "main"]


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``skybake report`` to ``p``; returns ``p``."""
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default: docs/ of the repository)")
    p.add_argument("--quick", action="store_true", help="3 scenes on one atmosphere")
    p.add_argument("--models", default=None, metavar="A,B",
                   help="comma-separated models (default: all; the reference always runs); "
                        "blender-ms, blender-ss, blender-preetham, blender-hosek: Blender "
                        "5.0's own Sky Texture, rendered through bpy (skipped without it)")
    p.add_argument("--stability", action="store_true",
                   help="write stability.md (stiff and extreme cases) instead of the report")
    p.add_argument("--directions", type=int, default=640, metavar="N",
                   help="Fibonacci directions on the upper hemisphere (default 640; + 360 band)")
    p.add_argument("--fast", action="store_true",
                   help="small table settings (skybake.evaluation.runner.FAST_OPTIONS) "
                        "for every model")
    p.add_argument("--quiet", action="store_true")
    return p


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``report`` subcommand to an argparse subparsers object."""
    sp = subparsers.add_parser("report", help="error-vs-run-time report (docs/report.md)")
    add_arguments(sp)
    sp.set_defaults(func=main)
    return sp


def _default_out() -> Path:
    return Path(__file__).resolve().parent.parent / "docs"


def main(argv: list[str] | argparse.Namespace | None = None) -> int:
    """Run ``skybake report``; ``argv`` is a list of words or a parsed Namespace."""
    if isinstance(argv, argparse.Namespace):
        args = argv
    else:
        args = add_arguments(argparse.ArgumentParser(prog="skybake report")).parse_args(argv)
    from ..core import models
    from .runner import BLENDER_ROWS, fast_options, row_names, run_report
    from .scenes import direction_set, scenarios
    from .stability import run_stability, stability_markdown
    from .writers import markdown_table, write_file, write_report
    say = None if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    names = [n.strip() for n in args.models.split(",") if n.strip()] if args.models else None
    if names:
        bad = [n for n in names if n not in row_names()]
        if bad:
            raise ValueError(f"--models: unknown model(s) {bad}; available: "
                             f"{', '.join(row_names())}")
    out = Path(args.out) if args.out else _default_out()
    if args.stability and names and any(n in BLENDER_ROWS for n in names):
        raise ValueError(f"--stability runs the models only, not {', '.join(BLENDER_ROWS)}")
    if args.stability:
        res = run_stability(names, progress=say)
        p = out / "stability.md"
        write_file(p, stability_markdown(res).encode())
        print(p)
        return 0
    if args.directions < 1:
        raise ValueError(f"--directions {args.directions} must be >= 1")
    opts = {n: fast_options(n) for n in models.names()} if args.fast else None
    rep = run_report(names, scenarios(args.quick), directions=direction_set(args.directions),
                     model_options=opts, progress=say)
    paths = write_report(rep, out)
    print(markdown_table(rep), end="")
    for p in paths.values():
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
