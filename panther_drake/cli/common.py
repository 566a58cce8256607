"""What the subcommands share: one-line errors, argument types, help with defaults, and one
output convention.

Every command prints a short summary for people (a few lines, a table where there are
several numbers) and where its files went; ``--metrics FILE`` writes the metrics as JSON;
``--json`` prints the same JSON to stdout instead of the summary (file notes then go to
stderr, so stdout parses); ``--quiet`` turns the progress bars off.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path


class CliError(Exception):
    """An error to report to the user in one line."""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help texts as written (paragraphs kept) with each option's default appended, unless
    the option has none or its help already names it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (not action.option_strings or default in (None, False, argparse.SUPPRESS)
                or "default" in text):
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors and help that shows the defaults."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError(f"{self.prog}: error: {message}")


def add_output_options(parser: argparse.ArgumentParser, metrics: bool = True) -> None:
    """``--metrics FILE.json`` (if ``metrics``), ``--json`` and ``--quiet``."""
    if metrics:
        parser.add_argument("--metrics", metavar="FILE.json",
                            help="write the metrics to this JSON file")
    parser.add_argument("--json", action="store_true",
                        help="print the metrics as JSON instead of the summary")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def table(rows: Iterable[tuple[str, object] | tuple[str, object, str]]) -> list[str]:
    """Aligned ``name  value unit`` lines (floats to 4 significant digits)."""
    rows = [tuple(r) + ("",) * (3 - len(r)) for r in rows]
    if not rows:
        return []
    width = max(len(r[0]) for r in rows)
    out = []
    for name, value, unit in rows:
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        out.append(f"  {name:<{width}}  {text}{' ' + unit if unit else ''}".rstrip())
    return out


def report(args: argparse.Namespace, metrics: dict, summary: Sequence[str],
           files: dict[str, str | Path | None] | None = None) -> None:
    """The output convention (module docstring): writes ``--metrics``, then prints the
    JSON (``--json``) or the ``summary`` lines, and where each written file went."""
    from panther_drake.outputs import json_ready, write_metrics

    files = dict(files or {})
    path = getattr(args, "metrics", None)
    if path:
        write_metrics(metrics, path)
        files["metrics"] = path
    as_json = getattr(args, "json", False)
    if as_json:
        print(json.dumps(json_ready(metrics), indent=2))
    else:
        for line in summary:
            print(line)
    for label, written in files.items():
        if written:
            print(f"{label}: {Path(written).resolve()}",
                  file=sys.stderr if as_json else sys.stdout)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def choice(kind: str, names) -> callable:
    """An argument type accepting one of ``names`` (a one-line error listing them)."""

    def parse(text: str) -> str:
        if text not in names:
            raise argparse.ArgumentTypeError(
                f"unknown {kind} {text!r}; choose one of {', '.join(names)}")
        return text

    return parse
