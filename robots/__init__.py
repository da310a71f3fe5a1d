"""Specs (and URDFs) of the arms and paper examples shipped with vsa_pin, installed as ``vsa_pin.robots``.

A *shipped arm* is one of these specs, named by its file stem (``panda``, ``vsa_arm2``,
``pendulum_stiff``, ...): :func:`vsa_pin.load_robot` and every ``vsa-pin`` command take
such a name wherever they take a spec file (:func:`resolve`).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["path", "resolve", "shipped"]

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


def resolve(value: str | Path) -> Path:
    """A spec file path as given, or the spec of the shipped arm named ``value``.

    ``value`` is a path when it names a file that exists, ends in ``.yaml``/``.yml`` or
    holds a folder separator; else it is a shipped arm's name (an unknown one lists them).
    """
    p = Path(value)
    if p.suffix in {".yaml", ".yml"} or p.exists() or len(p.parts) > 1:
        return p
    return path(str(value))
