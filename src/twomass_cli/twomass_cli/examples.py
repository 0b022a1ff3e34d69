"""The ``examples:`` section at the end of every ``twomass COMMAND --help``."""

from __future__ import annotations

import argparse

__all__ = ["example"]


def example(parser: argparse.ArgumentParser, *lines: str) -> None:
    """End ``parser``'s help with copy-paste command lines, kept as written."""
    # Raw: argparse would otherwise re-wrap the command lines and their comments.
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:\n" + "\n".join(f"  {line}" if line else "" for line in lines)
