"""``package://`` paths of a URDF resolve as ROS resolves them, wherever the URDF sits."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pinocchio as pin
import pytest

import vsa_pin
from vsa_pin.urdf import package_description

from .helpers import ROBOTS

MESH_URDF = (ROBOTS / "pendulum.urdf").read_text()


def _urdf_with_mesh(path: Path, package: str) -> Path:
    """The pendulum's URDF with a visual mesh referenced as package://PACKAGE/meshes/rod.stl."""
    text = re.sub(
        r"<visual>.*?</visual>",
        f'<visual><geometry><mesh filename="package://{package}/meshes/rod.stl"/></geometry></visual>',
        MESH_URDF, count=1, flags=re.S,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _package(root: Path, folder: str, name: str) -> Path:
    """A package folder with a package.xml naming ``name`` and one mesh."""
    pkg = root / folder
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "package.xml").write_text(f"<package format='3'><name>{name}</name></package>")
    (pkg / "meshes" / "rod.stl").write_text("solid rod\nendsolid rod\n")
    return pkg


def test_package_found_many_levels_above_the_urdf(tmp_path: Path) -> None:
    """A URDF six folders deep in its package finds the package by its package.xml, not its folder name."""
    pkg = _package(tmp_path / "ws" / "src", "arm_description_v2", "arm_description")
    urdf = _urdf_with_mesh(pkg / "a" / "b" / "c" / "d" / "e" / "arm.urdf", "arm_description")
    d = package_description(str(urdf), urdf)
    assert d.missing_packages == ()
    assert (d.package_dirs[0] / "arm_description" / "meshes" / "rod.stl").resolve() == pkg / "meshes" / "rod.stl"


def test_spec_package_dirs_and_ros_package_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A package outside the URDF's tree is found through the spec's package_dirs, or ROS_PACKAGE_PATH."""
    pkg = _package(tmp_path / "elsewhere" / "ws", "meshes_pkg", "meshes_pkg")
    urdf = _urdf_with_mesh(tmp_path / "robot" / "arm.urdf", "meshes_pkg")
    spec = {"urdf": str(urdf), "defaults": {"motor_inertia": 0.05, "max_deflection": 3.2, "spring": {"type": "linear", "stiffness": 50.0}}}
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    lost = vsa_pin.VSARobot.from_dict(spec)
    assert lost.description.missing_packages == ("meshes_pkg",)
    with pytest.raises(vsa_pin.ViewerUnavailable, match="package 'meshes_pkg' of its meshes not found .* add package_dirs"):
        vsa_pin.Viewer(lost)
    found = vsa_pin.VSARobot.from_dict({**spec, "package_dirs": ["elsewhere/ws"]}, base_dir=tmp_path)
    assert found.description.missing_packages == () and pkg.parent in found.description.package_dirs
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "elsewhere"))
    assert vsa_pin.VSARobot.from_dict(spec).description.missing_packages == ()


def test_bad_package_dirs_is_refused() -> None:
    """package_dirs must be a folder or a list of folders."""
    with pytest.raises(vsa_pin.SpecError, match=r"package_dirs: must be a folder or a list of folders \(got 3\)"):
        vsa_pin.VSARobot.from_dict({"urdf": "pendulum.urdf", "package_dirs": 3}, base_dir=ROBOTS)


def test_example_robot_data_urdf_by_path_loads_its_meshes(tmp_path: Path) -> None:
    """The Panda's URDF inside example-robot-data's share, given by path, loads every visual mesh."""
    erd = vsa_pin.load_robot("panda").description.urdf_path.resolve()
    spec = (ROBOTS / "panda.yaml").read_text().replace("urdf: example-robot-data:panda", f"urdf: {erd}")
    (tmp_path / "panda.yaml").write_text(spec)
    robot = vsa_pin.load_robot(tmp_path / "panda.yaml")
    d = robot.description
    assert d.missing_packages == ()
    geom = pin.buildGeomFromUrdf(robot.model, str(d.urdf_path), pin.GeometryType.VISUAL, package_dirs=[str(p) for p in d.package_dirs])
    assert geom.ngeoms > 0 and all(Path(g.meshPath).is_file() for g in geom.geometryObjects if g.meshPath)
    shutil.rmtree(tmp_path)
