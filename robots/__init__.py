"""Specs (and URDFs) of the arms and paper examples shipped with vsa_pin, installed as ``vsa_pin.robots``."""

from __future__ import annotations

from pathlib import Path

__all__ = ["path", "shipped"]

HERE = Path(__file__).resolve().parent


def shipped() -> dict[str, Path]:
    """Shipped spec name (file stem) → spec file."""
    return {p.stem: p for p in sorted(HERE.glob("*.yaml"))}


def path(name: str) -> Path:
    """The spec file of a shipped arm, by name (``"panda"``) or file name (``"panda.yaml"``)."""
    from vsa_pin.exceptions import UnknownNameError

    specs = shipped()
    key = name[:-5] if name.endswith(".yaml") else name
    if key not in specs:
        raise UnknownNameError(name, sorted(specs), what="shipped arm")
    return specs[key]
