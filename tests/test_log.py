"""Saved logs: what a log keeps of its run's world, its replay, and clear errors for every file it cannot read or write."""

from __future__ import annotations

import base64
import gzip
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import vsa_pin
from vsa_pin import LogFileError, SimLog
from vsa_pin import controllers as C

from .helpers import DATA, ROBOTS

WALL = {"name": "wall", "shape": "plane", "normal": [1.0, 0.0, 0.0], "offset": -0.2, "stiffness": 1e4}
"""Solid for x ≤ −0.2 m: the pendulum's bob touches it at sin q = 0.3."""


def _swing(robot: vsa_pin.VSARobot, duration: float = 0.3) -> SimLog:
    """The pendulum swung from hanging at 3 rad/s towards −x (where WALL stands), logged at 100 Hz."""
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0], dq=[3.0])
    return vsa_pin.simulate(plant, C.LinkSideController(robot, 5.0, 0.5, [0.0]), duration, 1000.0, progress=False, log_rate=100.0)


def _drawn(html: str) -> tuple[set[str], dict[str, np.ndarray]]:
    """A replay page's meshcat objects (paths) and the last placement set on each node."""
    import umsgpack

    made, placed = set(), {}
    for url in re.findall(r'"(data:application/(?:octet-binary|gzip);base64,[^"]*)"', html):
        raw = base64.b64decode(url.split(",", 1)[1])
        c = umsgpack.unpackb(gzip.decompress(raw) if url.startswith("data:application/gzip") else raw)
        path = c.get("path", "").removeprefix("/meshcat/")
        if c["type"] == "set_object":
            made.add(path)
        elif c["type"] == "set_transform":
            placed[path] = np.array(c["matrix"], dtype=float).reshape(4, 4).T
    return made, placed


def _objects(made: set[str]) -> set[str]:
    return {p.split("/")[2] for p in made if p.startswith("vsa_pin/environment/")}


# ---------------------------------------------------------------- the run's world
def test_a_log_keeps_the_world_of_its_run(tmp_path):
    """meta["environment"] holds the objects the run's arm could touch (a Scenario's, not its spec's); a saved log makes them again as they were."""
    spec = tmp_path / "arm.yaml"
    spec.write_text(
        f"urdf: {ROBOTS / 'pendulum.urdf'}\n"
        "defaults: {motor_inertia: 0.05, spring: {type: linear, stiffness: 10.0}}\n"
        "environment:\n  - {name: floor, shape: plane, normal: [0, 0, 1], offset: -2.0, stiffness: 1.0e4}\n",
        encoding="utf-8",
    )
    ball = {"name": "ball", "shape": "sphere", "radius": 0.1, "xyz": [1.0, 1.0, 1.0], "stiffness": 500.0, "color": [1.0, 0.0, 0.0]}
    log = vsa_pin.Scenario(str(spec), kp=5.0, kd=0.5, q_des=[0.0], q0=[0.0], duration=0.05, environment=[WALL, ball]).run()
    assert log.meta["format"] == vsa_pin.log.LOG_FORMAT == 7
    assert [o["name"] for o in log.meta["environment"]] == log.meta["contact_objects"] == ["wall", "ball"]
    back = SimLog.load(log.save(tmp_path / "run"))
    assert list(back.environment) == [vsa_pin.ContactObject.from_dict(o) for o in (WALL, ball)]
    bare = vsa_pin.Scenario(str(spec), kp=5.0, kd=0.5, q_des=[0.0], q0=[0.0], duration=0.05).run()
    assert [o.name for o in bare.environment] == ["floor"]


def test_replay_draws_the_run_s_world_and_robot(tmp_path):
    """to_html without a robot draws the run's objects (one added in Python, not the spec file's) and the run's robot after its file was edited; a given robot is drawn in the run's world and left as it was."""
    spec = tmp_path / "arm.yaml"
    text = (
        f"urdf: {ROBOTS / 'pendulum.urdf'}\n"
        "defaults: {motor_inertia: 0.05, spring: {type: linear, stiffness: 10.0}}\n"
        "environment:\n  - {name: floor, shape: plane, normal: [0, 0, 1], offset: -2.0, stiffness: 1.0e4}\n"
    )
    spec.write_text(text, encoding="utf-8")
    robot = vsa_pin.load_robot(spec)
    robot.environment.remove("floor")
    robot.environment.add(**WALL)
    log = _swing(robot)
    assert log.contact_peak.max() > 10.0  # the bob hits the wall
    spec.write_text(text.replace("defaults:", "base: {xyz: [0, 0, 1.5]}\ndefaults:"), encoding="utf-8")  # edited since the run
    made, placed = _drawn(log.to_html(tmp_path / "run.html").read_text())
    assert _objects(made) == {"wall"}
    assert np.allclose(placed["vsa_pin/link"], np.eye(4))  # the run's base, not the edited file's
    other = vsa_pin.load_robot(spec)
    made, placed = _drawn(log.to_html(tmp_path / "given.html", other).read_text())
    assert _objects(made) == {"wall"} and placed["vsa_pin/link"][2, 3] == 1.5
    assert other.environment.names == ("floor",)


def test_an_older_log_loads_and_replays_its_robot_s_world(tmp_path):
    """A stored log of format 5 (before logs kept their world) loads, has no world of its own, and replays the given robot's."""
    old = SimLog.load(DATA / "pendulum_wall_format5.npz")
    assert old.meta["format"] == 5 and old.environment is None and old.contact_force.shape == (len(old.t), 1, 3)
    assert old.contact_peak.max() == pytest.approx(93.08, abs=0.01) and old.joint_names == ("hinge",)
    robot = vsa_pin.load_robot(ROBOTS / "pendulum_stiff.yaml")
    robot.environment.add(**WALL)
    made, _ = _drawn(old.to_html(tmp_path / "old.html", robot).read_text())
    assert _objects(made) == {"wall"}


# ---------------------------------------------------------------- the joint stiffness
def test_the_log_keeps_the_joint_stiffness_of_each_sample(backend, tmp_path):
    """log.stiffness is ∂ψ/∂φ at each sample's θ − q and σ (a central difference of ψ to 1e-6), through a SigmaChange; saved and loaded unchanged."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.3, 0.2])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, [0.6, -0.1]), 0.1, 1000.0, progress=False,
                           events=[vsa_pin.SigmaChange(0.05, [0.05, 0.15])])
    phi, sigma, h = log.theta - log.q, np.asarray(log.sigma), 1e-6
    fd = np.array([(robot.spring_torque(p + h, s) - robot.spring_torque(p - h, s)) / (2 * h) for p, s in zip(phi, sigma)])
    assert log.stiffness.shape == (len(log.t), 2) and np.allclose(log.stiffness, fd, rtol=1e-6)
    assert not np.allclose(log.stiffness[10], log.stiffness[-1], rtol=1e-2)  # σ changed at 0.05 s, and K with it
    assert np.array_equal(SimLog.load(log.save(tmp_path / "run")).stiffness, log.stiffness)


def test_the_log_s_joint_stiffness_follows_the_pair_s_co_contraction(tmp_path):
    """On the qbmove-like pair arm log.stiffness is ka[cosh(a(θ_a − q)) + cosh(a(θ_b − q))] per sample (1e-12) as the motors stiffen the joints; a log without it loads with None."""
    robot = vsa_pin.load_robot(ROBOTS / "qbmove_arm2.yaml", native=False)  # m > n: pure Python
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.3, 0.2])
    ctrl = C.LinkSideController(robot, 20.0, 2.0, [0.3, 0.2], sigma_des=0.2, ks=20.0)
    log = vsa_pin.simulate(plant, ctrl, 0.2, 1000.0, progress=False)
    k, a = np.array([3.0, 1.5]), 10.0
    th, q = log.theta, log.q
    want = k * a * (np.cosh(a * (th[:, [0, 2]] - q)) + np.cosh(a * (th[:, [1, 3]] - q)))
    assert np.allclose(log.stiffness, want, rtol=1e-12, atol=0.0)
    assert np.all(log.stiffness[-1] > 1.2 * log.stiffness[0])  # s went from 0.1 towards 0.2: stiffer
    path = log.save(tmp_path / "run")
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files if name not in ("meta", "stiffness")}
        meta = json.loads(str(data["meta"]))
    older = SimLog.load(_write(tmp_path / "older.npz", arrays, meta))
    assert older.stiffness is None and np.array_equal(older.theta, log.theta)
    assert SimLog.load(DATA / "pendulum_wall_format5.npz").stiffness is None


# ---------------------------------------------------------------- files it cannot write
def test_save_and_replay_refuse_a_missing_folder_before_any_work(tmp_path):
    """save and to_html name the path and the missing folder (to_html before it needs a robot); a meta value that is not JSON is named and nothing is written."""
    log = _swing(vsa_pin.load_robot(ROBOTS / "pendulum_stiff.yaml"), 0.02)
    with pytest.raises(LogFileError, match=re.escape("nope/run.npz: cannot write the log: folder 'nope' does not exist (create it first)")):
        log.save("nope/run.npz")
    log.meta["spec_file"] = None  # no robot to be found: the folder is checked first
    with pytest.raises(LogFileError, match=re.escape("nope/x.html: cannot write the replay: folder 'nope' does not exist (create it first)")):
        log.to_html("nope/x.html")
    with pytest.raises(LogFileError, match=re.escape(f"{tmp_path}: cannot write the replay: the path is a folder")):
        log.to_html(tmp_path)
    log.meta["note"] = {1, 2}
    with pytest.raises(LogFileError, match=re.escape(f"{tmp_path / 'run.npz'}: meta.note: cannot be saved as JSON")):
        log.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- files it cannot read
@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, Any]]:
    """The arrays and meta of a saved 2-joint log with one contact object (a wall the arm never reaches)."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    robot.environment.add(name="wall", shape="plane", normal=[1.0, 0.0, 0.0], offset=-5.0, stiffness=1e4)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.3, 0.2])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, [0.3, 0.2]), 0.02, 1000.0, progress=False)
    with np.load(log.save(tmp_path_factory.mktemp("log") / "run.npz")) as data:
        arrays = {k: data[k] for k in data.files if k != "meta"}
        meta = json.loads(str(data["meta"]))
    return arrays, meta


def _write(path: Path, arrays: dict[str, Any], meta: Any) -> Path:
    np.savez_compressed(path, meta=np.array(json.dumps(meta)), **arrays)
    return path


BROKEN = [
    ("truncated q", lambda a, m: a.update(q=a["q"][:-1]), "q: has shape (10, 2); a log of 11 samples and 2 joints (shoulder, elbow) needs (11, 2)"),
    ("wrong width", lambda a, m: a.update(theta=a["theta"][:, :1]), "theta: has shape (11, 1); a log of 11 samples and 2 joints (shoulder, elbow) needs (11, 2)"),
    ("joints named", lambda a, m: m.update(joint_names=["shoulder"]), "q: has shape (11, 2); a log of 11 samples and 1 joints (shoulder) needs (11, 1)"),
    ("empty t", lambda a, m: a.update(t=a["t"][:0]), "t: is empty: a log has at least one sample"),
    ("t backwards", lambda a, m: a.update(t=a["t"][::-1].copy()), "t: must increase (sample 1 at 0.018 s follows 0.02 s)"),
    ("two objects", lambda a, m: a.update(contact_force=np.zeros((11, 2, 3))),
     "contact_force: has shape (11, 2, 3); a log of 11 samples and 1 contact objects (wall) needs (11, 1, 3)"),
    ("objects named", lambda a, m: m.update(contact_objects="wall"), "meta.contact_objects: must be a list of contact object names (got 'wall')"),
    ("world", lambda a, m: m.update(environment=[]), "meta.environment: must be the run's objects (wall, as in meta.contact_objects) as mappings"),
    ("format text", lambda a, m: m.update(format="5"), "meta.format: must be a whole number, the log's format (got '5')"),
    ("format 0", lambda a, m: m.update(format=0), "meta.format: must be 1 or more (got 0)"),
    ("missing", lambda a, m: a.pop("dq"), "dq: missing from the file: every log has it"),
    ("text", lambda a, m: a.update(V=np.array(["x"] * 11)), "V: must hold numbers (got an array of <U1)"),
    ("by change", lambda a, m: a.update(kp_starts=np.array([0, 30])),
     "kp: is kept by change as starts (2,) and values (1, 2, 2); a log of 11 samples and 2 joints (shoulder, elbow) needs "
     "whole-number starts (changes,) and values (changes, 2, 2)"),
    ("stiffness", lambda a, m: a.update(stiffness=a["stiffness"][:, :1]),
     "stiffness: has shape (11, 1); a log of 11 samples and 2 joints (shoulder, elbow) needs (11, 2)"),
    ("starts", lambda a, m: a.update(sigma_starts=np.array([3])), "sigma: is kept by change: its starts must increase from row 0 and stay below 11 (the samples)"),
]


@pytest.mark.parametrize(("change", "message"), [b[1:] for b in BROKEN], ids=[b[0] for b in BROKEN])
def test_an_inconsistent_log_is_refused_naming_the_field(saved, tmp_path, change, message):
    """A log whose arrays disagree with t or meta (rows, widths, objects), or whose meta breaks a rule, is refused on load, naming the field."""
    arrays, meta = ({k: v.copy() for k, v in saved[0].items()}, json.loads(json.dumps(saved[1])))
    change(arrays, meta)
    path = _write(tmp_path / "bad.npz", arrays, meta)
    with pytest.raises(LogFileError) as e:
        SimLog.load(path)
    assert str(e.value) == f"{path}: {message}"


def test_files_that_are_no_log_are_refused_naming_the_file(saved, tmp_path):
    """A missing file, a folder, a foreign file, a cut-short or damaged archive, a meta that is no mapping: one clear error each."""
    arrays, meta = saved
    good = _write(tmp_path / "good.npz", arrays, meta)
    assert SimLog.load(tmp_path / "good").joint_names == ("shoulder", "elbow")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    damaged = tmp_path / "damaged.npz"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(damaged, "w", zipfile.ZIP_STORED) as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info.filename))
    raw = bytearray(damaged.read_bytes())
    at = raw.index(b"\x93NUMPY", raw.index(b"q.npy")) + 200
    raw[at : at + 8] = b"\xff" * 8  # q's bytes changed: its CRC no longer matches
    damaged.write_bytes(bytes(raw))
    cases = [
        (tmp_path / "none.npz", "log file not found"),
        (tmp_path, "is a folder, not a log file"),
        (DATA / "panda_mixed.yaml", "not a vsa_pin log (not an .npz archive, or one cut short)"),
        (cut, "not a vsa_pin log (not an .npz archive, or one cut short)"),
        (damaged, "not a vsa_pin log, or a damaged one (BadZipFile: Bad CRC-32 for file 'q.npy')"),
        (_write(tmp_path / "list.npz", arrays, [1, 2]), "meta: must be a mapping (got list)"),
        (tmp_path / "nometa.npz", "meta: missing: a vsa_pin log keeps its meta as JSON"),
    ]
    np.savez_compressed(tmp_path / "nometa.npz", **arrays)
    for path, message in cases:
        with pytest.raises(LogFileError) as e:
            SimLog.load(path)
        assert str(e.value) == f"{path}: {message}", path
