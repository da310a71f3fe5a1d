"""Options shared by the example scripts."""

from __future__ import annotations

import argparse
from pathlib import Path


def parse(doc: str, duration: float, argv: list[str] | None = None) -> argparse.Namespace:
    """--duration [s], --out (folder for the PNGs, default next to the scripts), --no-view."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=duration, help=f"simulated time [s] (default {duration:g})")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent, help="folder for the PNGs")
    ap.add_argument("--no-view", action="store_true", help="headless (no live view; the default here)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    return args
