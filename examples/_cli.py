"""Options shared by the example scripts."""

from __future__ import annotations

import argparse
from pathlib import Path


def parse(doc: str, duration: float | None = None, argv: list[str] | None = None) -> argparse.Namespace:
    """--duration [s] (for the scripts that simulate), --out (folder for the PNGs, default next
    to the scripts), --no-view."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    if duration is not None:
        ap.add_argument("--duration", type=float, default=duration, help=f"simulated time [s] (default {duration:g})")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent, help="folder for the PNGs")
    ap.add_argument("--no-view", action="store_true", help="headless (no live view; the default here)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    return args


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


def finish(ax, xlabel: str, ylabel: str, title: str, path: Path) -> None:  # type: ignore[no-untyped-def]
    """Label one axes, grid and legend it, and save its figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(ax.figure, path)
