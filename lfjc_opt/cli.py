"""The ``lfjc-opt`` command line: each package registers its own subcommands."""

from __future__ import annotations

import argparse
import importlib
import sys

from lfjc_opt.errors import LfjcError

__all__ = ["main", "build_parser"]

#: Modules whose ``register(subparsers)`` adds subcommands (imported when the CLI starts).
COMMAND_MODULES = ("lfjc_opt.commands", "estimation.commands", "mpc.commands", "lfjc_opt.demo")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every package's subcommands."""
    parser = argparse.ArgumentParser(
        prog="lfjc-opt",
        description="Parameter estimation and MPC for the Quanser IP02 + LFJC-E flexible joint cart.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI on `argv` (sys.argv when None); bad input prints ``lfjc-opt: error: …`` on stderr and returns 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (LfjcError, OSError) as exc:
        print(f"lfjc-opt: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
