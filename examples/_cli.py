"""Options shared by the example scripts: --duration, --out, --no-view, checked before anything runs."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

HERE = Path(__file__).resolve().parent


class Parser(argparse.ArgumentParser):
    """argparse, with a wrong command line reported in one line (exit status 2), not the usage text."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _seconds(text: str) -> float:
    """An argparse type: a finite duration > 0 [s]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds (got {text!r})") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0 (got {text!r})")
    return value


def parse(
    doc: str,
    duration: float | None = None,
    argv: Sequence[str] | None = None,
    *,
    outputs: Sequence[str] = (),
    options: Callable[[argparse.ArgumentParser], None] | None = None,
    check: Callable[[argparse.ArgumentParser, argparse.Namespace], None] | None = None,
    view: bool = False,
) -> argparse.Namespace:
    """The options every example takes, and the script's own (``options`` adds them).

    --duration [s] (default ``duration``; a script that simulates nothing, ``duration=None``,
    accepts it and says it has no effect), --out (the folder for the files named in
    ``outputs``, default next to the scripts), --no-view (``view``: the script shows the live
    view unless it is given; else it never does and takes it for uniformity). ``check`` checks
    the script's own options (``ap.error`` for a bad one). The folder is checked and created
    before the script runs: a file in its place, a folder that cannot be made or written, or
    an output name taken by a folder is a one-line error (exit status 2). A rerun replaces
    the script's own files.
    """
    ap = Parser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    if duration is None:
        ap.add_argument("--duration", type=_seconds, metavar="S", help="simulated time [s]: this script simulates nothing, so it has no effect")
    else:
        ap.add_argument("--duration", type=_seconds, default=duration, metavar="S", help=f"simulated time [s] (default {duration:g})")
    written = ", ".join(outputs) or "the outputs"
    ap.add_argument("--out", type=Path, default=HERE, metavar="DIR",
                    help=f"folder for {written}, created if missing; a rerun replaces them (default: next to the scripts, {HERE})")
    ap.add_argument("--no-view", action="store_true",
                    help="headless: no live view in the browser" if view else "headless (this script has no live view: no effect)")
    if options is not None:
        options(ap)
    args = ap.parse_args(argv)
    if duration is None and args.duration is not None:
        print(f"note: --duration {args.duration:g}: {ap.prog} simulates nothing; it has no effect", file=sys.stderr)
    if check is not None:
        check(ap, args)
    prepare(ap, args.out, outputs)
    return args


def prepare(ap: argparse.ArgumentParser, folder: Path, names: Sequence[str] = (), option: str = "--out") -> None:
    """Make ``folder`` (and its parents) for the files ``names``, or end with a one-line error saying why not."""
    if folder.exists() and not folder.is_dir():
        ap.error(f"{option}: {folder} exists and is not a folder" + ("; --out names the folder the outputs go into" if option == "--out" else ""))
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"{option}: cannot create the folder {folder} ({e.strerror or e})")
    if not os.access(folder, os.W_OK | os.X_OK):
        ap.error(f"{option}: the folder {folder} is not writable")
    for name in names:
        target = folder / name
        if target.is_dir():
            ap.error(f"{option}: {target} is a folder; the script writes a file of that name")
        if target.exists() and not os.access(target, os.W_OK):
            ap.error(f"{option}: {target} exists and is not writable")


def pyplot():  # type: ignore[no-untyped-def]
    """matplotlib.pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path) -> None:  # type: ignore[no-untyped-def]
    """Lay out, write the PNG, say where."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"plot in {path}")


def label(ax, ylabel: str) -> None:  # type: ignore[no-untyped-def]
    """Label one axes' y axis, grid and legend it (a panel above the one :func:`finish` labels)."""
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def finish(ax, xlabel: str, ylabel: str, title: str, path: Path) -> None:  # type: ignore[no-untyped-def]
    """Label one axes, grid and legend it, and save its figure."""
    ax.set_xlabel(xlabel)
    ax.set_title(title, fontsize=10)
    label(ax, ylabel)
    save(ax.figure, path)
