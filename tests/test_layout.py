"""The package layout: floors as folders, each re-exporting a sorted ``__all__``; the flat layout's paths still import."""

from __future__ import annotations

import importlib
import pickle
import pkgutil

import numpy as np
import pytest

import vsa_pin
from vsa_pin import _moved

PACKAGES = ("backends", "controllers", "dynamics", "model", "model.springs", "simulation", "studies", "view")


@pytest.mark.parametrize("old", sorted(_moved.MOVED))
def test_an_old_module_path_is_the_new_module(old: str) -> None:
    """``vsa_pin.<old>`` imports the very module object of its new path, by import and by attribute."""
    new = importlib.import_module(f"vsa_pin.{_moved.MOVED[old]}")
    assert importlib.import_module(f"vsa_pin.{old}") is new
    assert getattr(vsa_pin, old) is new
    assert _moved.flat_name(new.__name__) == f"vsa_pin.{old}"


def test_old_submodule_paths_of_the_springs_and_the_loop() -> None:
    """A module below a moved package (vsa_pin.springs.linear) and the old loop module's names import as before."""
    import vsa_pin.model.springs.linear as linear
    import vsa_pin.springs.linear as old_linear
    from vsa_pin.simulation import DEFAULT_LOG_RATE, simulate
    from vsa_pin.springs.linear import LinearSpring

    assert old_linear is linear and LinearSpring is linear.LinearSpring
    assert simulate is vsa_pin.simulate and DEFAULT_LOG_RATE == vsa_pin.simulation.loop.DEFAULT_LOG_RATE
    assert _moved.flat_name("vsa_pin.simulation.loop") == "vsa_pin.simulation"
    assert _moved.flat_name("vsa_pin.model.springs.linear") == "vsa_pin.springs.linear"
    assert _moved.flat_name("vsa_pin.controllers.link_side") == "vsa_pin.controllers.link_side"  # never moved
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("vsa_pin.no_such_module")


def test_every_module_has_one_flat_name_that_imports_it() -> None:
    """Every module of the package maps to a flat-layout name that imports the same module (the sweep fingerprint's names)."""
    names = [m.name for m in pkgutil.walk_packages(vsa_pin.__path__, "vsa_pin.") if not m.name.startswith("vsa_pin._kernel")]
    flat = {}
    for name in names:
        module = importlib.import_module(name)
        old = _moved.flat_name(name)
        if name == "vsa_pin.simulation.loop":  # the old loop module is now its package, which re-exports the loop's names
            package = importlib.import_module(old)
            assert all(getattr(package, n) is getattr(module, n) for n in module.__all__)
            continue
        assert importlib.import_module(old) is module, name
        assert old not in flat, (old, flat.get(old), name)
        flat[old] = name
    assert len(names) > 40


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_reexports_a_sorted_all(package: str) -> None:
    """Each package's ``__all__`` is sorted, without duplicates, and every name in it resolves."""
    module = importlib.import_module(f"vsa_pin.{package}")
    names = list(module.__all__)
    assert names == sorted(set(names))
    assert all(hasattr(module, n) for n in names)


def test_a_pickle_naming_the_flat_layout_loads() -> None:
    """An object pickled when its class lived at vsa_pin.trajectory loads into today's class."""
    t = vsa_pin.Trajectory([0.0, 1.0], [[0.0], [0.5]])
    data = pickle.dumps(t, protocol=2)
    assert b"cvsa_pin.controllers.trajectory\nTrajectory\n" in data
    old = data.replace(b"cvsa_pin.controllers.trajectory\nTrajectory\n", b"cvsa_pin.trajectory\nTrajectory\n")
    back = pickle.loads(old)
    assert type(back) is vsa_pin.Trajectory and np.array_equal(back.positions, t.positions)
