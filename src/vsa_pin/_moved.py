"""The module paths of vsa_pin's flat layout, kept working after the grouping into packages.

Until 2026-12 every module sat at the top of the package (``vsa_pin.robot``, ``vsa_pin.plant``,
``vsa_pin.springs.linear``, ...). They now live in packages that read like the data path
(``model/``, ``dynamics/``, ``controllers/``, ``simulation/``, ``studies/``, ``view/``). An old path
imports the very module object of the new one (so ``monkeypatch`` and ``pickle`` see one module),
and the sweep journal's fingerprint names library classes by their old path (:func:`flat_name`),
so a journal written before the grouping still resumes.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
from typing import Any

__all__ = ["MOVED", "flat_name", "install"]

MOVED: dict[str, str] = {
    "conditions": "dynamics.conditions",
    "contact": "dynamics.contact",
    "energy": "dynamics.energy",
    "environment": "model.environment",
    "equilibrium": "dynamics.equilibrium",
    "events": "simulation.events",
    "log": "simulation.log",
    "meshes": "view.meshes",
    "metrics": "studies.metrics",
    "native": "backends.native",
    "perturbation": "model.perturbation",
    "plant": "dynamics.plant",
    "plotting": "view.plotting",
    "recorder": "simulation.recorder",
    "robot": "dynamics.robot",
    "scenario": "studies.scenario",
    "sensors": "simulation.sensors",
    "spec": "model.spec",
    "spec_template": "model.spec_template",
    "springs": "model.springs",
    "sweeps": "studies.sweeps",
    "trajectory": "controllers.trajectory",
    "urdf": "model.urdf",
    "viewer": "view.viewer",
}
"""Old name below ``vsa_pin`` → new name below ``vsa_pin`` (``simulation``, the old loop module,
is now the package ``vsa_pin.simulation``, which re-exports the loop's names)."""

_PACKAGE = __name__.rsplit(".", 1)[0]
_FLAT = sorted(((f"{_PACKAGE}.{new}", f"{_PACKAGE}.{old}") for old, new in MOVED.items()), key=lambda p: -len(p[0]))
_FLAT.insert(0, (f"{_PACKAGE}.simulation.loop", f"{_PACKAGE}.simulation"))


def _new_name(fullname: str) -> str | None:
    """The grouped name of an old dotted module name, or None if it did not move."""
    if not fullname.startswith(_PACKAGE + "."):
        return None
    rest = fullname[len(_PACKAGE) + 1:]
    head, _, tail = rest.partition(".")
    if head not in MOVED:
        return None
    return f"{_PACKAGE}.{MOVED[head]}" + (f".{tail}" if tail else "")


def flat_name(module: str) -> str:
    """A vsa_pin module's name in the flat layout (``vsa_pin.dynamics.robot`` → ``vsa_pin.robot``);
    any other name is returned unchanged. Sweep fingerprints use it, so they do not depend on the layout."""
    for new, old in _FLAT:
        if module == new or module.startswith(new + "."):
            return old + module[len(new):]
    return module


class _Alias(importlib.abc.Loader):
    """Loads an old path as the module of its new one (the same object in ``sys.modules``)."""

    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        return types.ModuleType(spec.name)

    def exec_module(self, module: types.ModuleType) -> None:
        sys.modules[module.__name__] = importlib.import_module(self.target)


class _Finder(importlib.abc.MetaPathFinder):
    """Finds vsa_pin's old module paths."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        new = _new_name(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Alias(new))


def install() -> None:
    """Make the old paths importable (once per process)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())  # before the path finder, which would load a second copy below an alias


def old_attribute(name: str) -> types.ModuleType | None:
    """``vsa_pin.<name>`` for an old module name (``vsa_pin.robot`` after ``import vsa_pin``), else None."""
    if name in MOVED:
        return importlib.import_module(f"{_PACKAGE}.{name}")
    return None
