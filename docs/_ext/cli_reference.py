"""The ``lfjc-opt`` parser for sphinx-argparse, its help texts escaped for reStructuredText.

The help texts are plain text for a terminal (``lqr_``, ``*.csv``, ``|x|``); sphinx-argparse
parses them as reST, so each reST mark in them is escaped to print as written.
"""

from __future__ import annotations

import argparse
import re

from lfjc_opt.cli.main import build_parser

_MARKUP = re.compile(r"([\\*`|_\[\]])")


def _escape(text: str | None) -> str | None:
    return None if text is None else _MARKUP.sub(r"\\\1", text)


def _escape_parser(parser: argparse.ArgumentParser) -> None:
    parser.description = _escape(parser.description)
    parser.epilog = _escape(parser.epilog)
    for action in parser._actions:
        if action.help and action.help != argparse.SUPPRESS:
            action.help = _escape(action.help)
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                choice.help = _escape(choice.help)
            for sub in dict.fromkeys(action.choices.values()):
                _escape_parser(sub)


def parser() -> argparse.ArgumentParser:
    """`lfjc_opt.cli.main.build_parser` with every help text escaped for reST."""
    built = build_parser()
    _escape_parser(built)
    return built
