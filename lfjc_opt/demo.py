"""``lfjc-opt demo``: the main job on the built-in defaults, writing its figures to a folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from lfjc_opt.experiments import synthesize
from lfjc_opt.parameters import Parameters
from lfjc_opt.plotting import plot_log
from lfjc_opt.report import format_model_report, model_report

__all__ = ["register", "run_demo"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``demo`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("demo", help="the whole chain on the handout's rig, figures to --out")
    p.add_argument("--out", default="out", metavar="DIR", help="folder for figures and JSON (default: out)")
    p.set_defaults(func=lambda args: run_demo(Path(args.out)))


def run_demo(out: Path) -> int:
    """Model report, then a synthetic clamped free-oscillation log and its plot in `out`."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    params = Parameters.handout()
    print("== Model (handout Assignment 2) ==")
    print(format_model_report(model_report(params)))
    log = synthesize("free-oscillation", params, duration=5.0, seed=0)
    log.to_csv(out / "free_oscillation.csv")
    plot_log(log).savefig(out / "free_oscillation.png", dpi=120)
    print(f"\nwrote {out / 'free_oscillation.csv'} and {out / 'free_oscillation.png'}")
    return 0
