"""The vsa-pin command line: through a subprocess as a person would run it (the console script), and in-process
through ``vsa_pin.cli.main``, the console script's entry point, where a test checks what a command prints and
returns (the same parser, messages and exit status, without starting Python again)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import vsa_pin

from .helpers import DATA, ROBOTS


def vsa_pin_cmd() -> list[str]:
    exe = Path(sys.executable).parent / "vsa-pin"
    return [str(exe)] if exe.exists() else [shutil.which("vsa-pin") or "vsa-pin"]


def run(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([*vsa_pin_cmd(), *args], capture_output=True, text=True, timeout=timeout, cwd=cwd)


@pytest.fixture
def cli(capsys, monkeypatch):  # type: ignore[no-untyped-def]
    """Runs `vsa-pin ARGS` in this process (``cwd``: from that folder): returns a CompletedProcess as ``run`` does."""
    from vsa_pin.cli import main

    def call(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
        capsys.readouterr()
        with monkeypatch.context() as m:
            if cwd is not None:
                m.chdir(cwd)
            try:
                code = main(list(args))
            except SystemExit as done:  # the parser's own errors and --help
                code = done.code if isinstance(done.code, int) else int(done.code is not None)
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(["vsa-pin", *args], code, out, err)

    return call


def test_demo_headless(tmp_path, cli):
    """`vsa-pin demo --no-view` runs the Panda through the gain switch, writes the plot and the replay named by the arm, and summarises; another arm's demo keeps them."""
    p = run("demo", "--no-view", "--duration", "0.6", "--out", str(tmp_path / "demo"))
    assert p.returncode == 0, p.stderr
    assert "summary: final |q - q_d| = " in p.stdout and "µs (median)" in p.stdout
    assert "backend: native (compiled kernel)" in p.stdout or "backend: python (" in p.stdout
    assert (tmp_path / "demo" / "panda.png").read_bytes()[:4] == b"\x89PNG"
    assert "vsaPinCommands" in (tmp_path / "demo" / "panda.html").read_text()
    panda = {name: (tmp_path / "demo" / name).read_bytes() for name in ("panda.png", "panda.html")}
    ur5 = cli("demo", "ur5", "--no-view", "--duration", "0.1", "--out", str(tmp_path / "demo"))
    assert ur5.returncode == 0, ur5.stderr
    assert f"plot:   {tmp_path / 'demo' / 'ur5.png'}" in ur5.stdout and (tmp_path / "demo" / "ur5.html").is_file()
    assert {name: (tmp_path / "demo" / name).read_bytes() for name in panda} == panda
    assert sorted(f.name for f in (tmp_path / "demo").iterdir()) == ["panda.html", "panda.png", "ur5.html", "ur5.png"]


def test_simulate_writes_npz_png_html(tmp_path, cli):
    """`vsa-pin simulate` with a push writes a log with the required arrays, a plot and a replay."""
    p = cli(
        "simulate", str(ROBOTS / "vsa_arm2.yaml"), "--controller", "motor-pd", "--kp", "200", "--kd", "3",
        "--q-des", "2.8,-0.3", "--duration", "0.3", "--torque-feedback", "0.05", "--impulse", "shoulder:0.1:0.15:5",
        "--out", str(tmp_path / "run.npz"), "--plot", str(tmp_path / "run.png"), "--html", str(tmp_path / "run.html"), "--no-view",
    )
    assert p.returncode == 0, p.stderr
    with np.load(tmp_path / "run.npz") as data:
        for name in ("t", "q", "dq", "theta", "dtheta", "u", "qbar"):
            assert name in data.files
        assert data["q"].shape[1] == 2 and data["tau_ext"][:, 0].max() == 5.0
    assert (tmp_path / "run.png").stat().st_size > 1000 and (tmp_path / "run.html").stat().st_size > 1000


def test_check_exit_codes(cli):
    """`vsa-pin check` exits 0 when (7), (8) hold and 1 when they fail, printing the report."""
    good = cli("check", str(ROBOTS / "pendulum_stiff.yaml"))
    assert good.returncode == 0 and "conditions (7), (8): hold" in good.stdout and "footnote 6" in good.stdout
    bad = cli("check", str(ROBOTS / "pendulum_soft.yaml"))
    assert bad.returncode == 1
    assert "hinge: minimum stiffness 3 N m/rad is below the gravity stiffness 4.905 N m/rad" in bad.stdout
    named = cli("check", "panda")
    assert named.returncode == 0


def test_errors_are_one_line_without_traceback(tmp_path, cli):
    """A broken spec, an unknown arm or a bad option value print one error line and exit non-zero (the first through the console script)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("urdf: example-robot-data:panda\njoints: {panda_joint9: {}}\n")
    procs = [run("check", str(bad))] + [cli(*args) for args in (("check", "pandas"), ("simulate", "panda", "--impulse", "nope", "--no-view"))]
    for p in procs:
        assert p.returncode == 1, p.args
        assert "Traceback" not in p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vsa-pin: error: "), p.stderr
    assert "unknown shipped arm 'pandas'; shipped arms are: " in procs[1].stderr


def test_init_spec_loads_back(tmp_path, cli):
    """`vsa-pin init URDF` prints a commented spec naming the URDF; saved, it loads with load_robot as written."""
    p = cli("init", str(DATA / "slider.urdf"), "--stiffness", "800", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "slider.urdf" in p.stdout and p.stdout.startswith("# VSA spec for slider")
    spec = tmp_path / "spec.yaml"
    spec.write_text(p.stdout)
    robot = vsa_pin.load_robot(spec)
    assert robot.joint_names == ("lift", "swing")
    data = yaml.safe_load(p.stdout)
    for name, joint in zip(robot.joint_names, robot.joints):
        assert joint.spring.stiffness_value == data["joints"][name]["spring"]["stiffness"] == 800.0
    out = tmp_path / "again.yaml"
    assert cli("init", "example-robot-data:ur5", "-o", str(out)).returncode == 0
    assert vsa_pin.load_robot(out).nq == 6
    again = cli("init", "example-robot-data:ur5", "-o", str(out))
    assert again.returncode == 1 and "exists; not overwritten" in again.stderr


@pytest.mark.parametrize("kind, motors", [("stiffness_motor", ("shoulder", "shoulder_sigma", "elbow")),
                                           ("pair", ("shoulder_a", "shoulder_b", "elbow"))])
def test_init_s_commented_stiffness_blocks_load_when_uncommented(tmp_path, cli, kind, motors):
    """The spec `init` writes has commented stiffness_motor: and pair: entries; uncommented as it says, each loads with its motors."""
    p = cli("init", str(ROBOTS / "vsa_arm2.urdf"), "-o", str(tmp_path / "arm.yaml"))
    assert p.returncode == 0, p.stderr
    lines = (tmp_path / "arm.yaml").read_text().splitlines()
    start = lines.index("  shoulder:  # revolute, range [-3.3, 3.3], effort 100")
    assert lines[start + 1] == "    spring: {type: linear, stiffness: 1000}  # [N m/rad]"
    block = [line for line in lines[start + 2:] if line.startswith("    # ")]
    other = "pair" if kind == "stiffness_motor" else "stiffness_motor"
    keep, skipping = [], False
    for line in block[2:]:  # the two lines of instructions, then the entries
        body = "    " + line[6:]
        head = body.strip().split(":")[0]
        if head in ("stiffness_motor", "pair"):
            skipping = head == other
        if not skipping:
            keep.append(body)
    edited = lines[: start + 1] + keep + [line for line in lines[start + 2:] if not line.startswith("    # ")]
    (tmp_path / "edited.yaml").write_text("\n".join(edited) + "\n")
    robot = vsa_pin.load_robot(tmp_path / "edited.yaml", native=False)
    assert robot.motor_names == motors and robot.actuator_kinds == (kind, "ordinary") and robot.sigma[0] == 0.1


@pytest.mark.parametrize("text, rule", [
    ("", 'the file is empty: a URDF is an XML file whose root element is <robot name="...">'),
    ("<robot/>", 'the <robot> element has no name attribute: write <robot name="my_arm">'),
    ('<robot name="x"/>', "no <link> element: a URDF describes at least one link (and joints between links)"),
    ('<robot name="x"><link/></robot>', "<link> number 1 has no name attribute"),
    ('<robot name="x"><link name="a"/></robot>',
     "the URDF has no movable joint (revolute, continuous or prismatic) that is not a mimic joint: nothing to make elastic"),
], ids=["empty", "no-robot-name", "no-link", "no-link-name", "no-joint"])
def test_init_says_what_a_urdf_lacks(tmp_path, capsys, text, rule):
    """`vsa-pin init` on an empty or malformed URDF prints one line saying what is missing, and nothing on stdout."""
    from vsa_pin.cli import main

    (tmp_path / "arm.urdf").write_text(text)
    assert main(["init", str(tmp_path / "arm.urdf")]) == 1
    out, err = capsys.readouterr()
    assert out == "" and err == f"vsa-pin: error: urdf '{tmp_path / 'arm.urdf'}': {rule}\n"


def test_check_prints_both_gain_bounds(capsys):
    """`vsa-pin check` prints (65)'s global, conservative bound and minimum_gain() at q_d, each said for what it is."""
    from vsa_pin import controllers as C
    from vsa_pin.cli import main

    assert main(["check", "panda"]) == 0
    lines = capsys.readouterr().out.splitlines()
    robot = vsa_pin.load_robot("panda")
    rep = robot.check_conditions()
    bound = C.MotorPDController(robot, 100.0, 1.0, robot.default_pose()).minimum_gain()
    assert f"{bound:.4g}" == "29.8" and f"{rep.gain_bound:.4g}" == "1.743e+04"
    assert lines[6:8] == [
        "  motor PD (65) gain bound, global (footnote 6: alpha3^2/alpha1 - alpha4 over the whole range, conservative; "
        "stable above it at every q_d): K_P > 1.743e+04 N m/rad",
        "  motor PD (65) gain bound at q_d = [0, 0.3, 0, -1.5, 0, 1.8, 0.8] rad (minimum_gain(): the Hessian of V_P1 at x_d): "
        "K_P > 29.8 N m/rad",
    ]
    assert main(["check", "vsa_arm2", "--q-des", "2.8,-0.3"]) == 0
    out = capsys.readouterr().out
    assert "global (footnote 6: alpha3^2/alpha1 - alpha4 over the whole range, conservative; stable above it at every q_d): K_P > 2014 N m/rad" in out
    assert "gain bound at q_d = [2.8, -0.3] rad (minimum_gain(): the Hessian of V_P1 at x_d): K_P > 39.42 N m/rad" in out
    assert main(["check", "acrobot", "--q-des", "0.5,0.3"]) == 1
    assert ("gain bound at q_d = [0.5, 0.3] rad (minimum_gain(): the Hessian of V_P1 at x_d): none (joint 'elbow' is passive: "
            "no motor position holds it against 3.519 N m)") in capsys.readouterr().out
    assert main(["check", "vsa_arm2", "--q-des", "1,2,3"]) == 1
    assert capsys.readouterr().err == "vsa-pin: error: --q-des needs 2 values, one per joint (shoulder, elbow); got shape (3,)\n"


def test_check_gives_65s_local_gain_bound_with_stiffness_motors_and_says_the_global_one_is_not_computed(capsys):
    """`vsa-pin check` on a spec with stiffness motors prints (65)'s bound at q_d, at the initial σ and K_S = 1, and says the global one is not computed."""
    from vsa_pin.cli import main

    assert main(["check", "panda_fsj", "--samples", "32"]) == 0
    bounds = [line for line in capsys.readouterr().out.splitlines() if "gain bound" in line]
    joints = ", ".join(f"panda_joint{i}" for i in range(1, 8))
    assert bounds == [
        f"  motor PD (65) gain bound, global: not computed for robots with stiffness motors or motor pairs (joints {joints}); "
        "the generalised (66) needs no gain bound",
        "  motor PD (65) gain bound at q_d = [0, 0.3, 0, -1.5, 0, 1.8, 0.8] rad with s_d the initial sigma and K_S = 1 N m/rad "
        "(it depends on both) (minimum_gain(): the Hessian of V_P1 at x_d): K_P > 32.01 N m/rad",
    ]


def test_help_shows_units():
    """Each command's --help names the units of its options."""
    from vsa_pin.cli import build_parser

    parser = build_parser()
    for cmd, unit in (("simulate", "[N m/rad]"), ("demo", "[s]"), ("check", "N m/rad"), ("init", "[N m/rad]")):
        sub = parser._subparsers._group_actions[0].choices[cmd]  # type: ignore[union-attr]
        assert unit in sub.format_help(), cmd
    assert run("simulate", "--help").returncode == 0  # and the console script prints it


def test_shipped_names_in_python_and_cli():
    """A shipped arm's name loads in Python as on the command line; an unknown one lists the shipped arms."""
    assert vsa_pin.load_robot("vsa_arm2").joint_names == vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml").joint_names
    try:
        vsa_pin.load_robot("no_such_arm")
    except vsa_pin.UnknownNameError as e:
        assert str(e).startswith("unknown shipped arm 'no_such_arm'; shipped arms are: ") and "panda" in e.valid
    else:
        raise AssertionError("an unknown arm name loaded")


def test_init_to_stdout_works_from_any_folder(tmp_path, cli):
    """A spec printed by `init` and saved in another folder loads there: its URDF path is absolute."""
    p = cli("init", str(ROBOTS / "vsa_arm2.urdf"), cwd=ROBOTS)
    assert p.returncode == 0, p.stderr
    (tmp_path / "sub").mkdir()
    spec = tmp_path / "sub" / "spec.yaml"
    spec.write_text(p.stdout)
    assert f"urdf: {(ROBOTS / 'vsa_arm2.urdf').resolve()}" in p.stdout
    assert vsa_pin.load_robot(spec).nq == 2


def test_degenerate_limits_are_flagged(tmp_path, cli):
    """A joint with lower = upper and effort 0: `init` writes a WARNING comment and says so; `check` warns."""
    urdf = (ROBOTS / "pendulum.urdf").read_text()
    import re

    urdf = re.sub(r"<limit[^>]*/>", "", urdf).replace(
        'type="continuous">', 'type="revolute">\n    <limit lower="0.5" upper="0.5" effort="0" velocity="1"/>'
    )
    path = tmp_path / "flat.urdf"
    path.write_text(urdf)
    p = cli("init", str(path), "-o", str(tmp_path / "flat.yaml"))
    assert p.returncode == 0, p.stderr
    assert "warning: joint 'hinge': the URDF's range [0.5, 0.5] has no width and effort limit is 0" in p.stderr
    assert "# WARNING: joint 'hinge'" in (tmp_path / "flat.yaml").read_text()
    c = cli("check", str(tmp_path / "flat.yaml"))
    assert "warning: joint 'hinge': its URDF range [0.5, 0.5] has no width" in c.stderr


def test_missing_output_folder_is_refused_before_the_run(tmp_path, cli):
    """`simulate --out nodir/run.npz` fails at once, before simulating, naming the folder."""
    p = cli("simulate", "vsa_arm2", "--controller", "link-side", "--duration", "100", "--no-view",
            "--out", str(tmp_path / "nodir" / "run.npz"))
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert f"the folder {tmp_path / 'nodir'} does not exist" in p.stderr
    assert "simulated" not in p.stdout


def test_simulate_with_model_error_sensors_and_metrics(tmp_path, cli):
    """--payload, --mass-scale, --noise, --resolution NNbit, --delay: the plant is perturbed, the log holds the readings, metrics are printed."""
    p = cli(
        "simulate", str(ROBOTS / "vsa_arm2.yaml"), "--q-des", "2.8,-0.3", "--duration", "0.5", "--no-view",
        "--payload", "forearm:0.5", "--mass-scale", "1.2", "--stiffness-scale", "0.9", "--noise", "theta:1e-5",
        "--resolution", "theta:17bit", "--delay", "1", "--velocity", "difference", "--seed", "4", "--out", str(tmp_path / "r.npz"),
    )
    assert p.returncode == 0, p.stderr
    assert "model error: the plant is mass x1.2, stiffness x0.9, payload 0.5 kg at 'forearm'" in p.stdout
    assert "metrics: verdict " in p.stdout and "steady-state error " in p.stdout and "energy decreasing: " in p.stdout
    log = vsa_pin.SimLog.load(tmp_path / "r.npz")
    step = 2 * np.pi / 2**17
    assert np.allclose(log.theta_meas / step, np.round(log.theta_meas / step), atol=1e-6)
    assert len(log.meta["plant_model"]["perturbations"]) == 2 and log.meta["controller_model"]["perturbations"] == []


def test_simulate_follows_a_trajectory_file(tmp_path, cli):
    """--trajectory reads a CSV with a header in any column order; the log's q_des is the reference, the run lasts to its end + 1 s."""
    f = tmp_path / "reach.csv"
    f.write_text("# a reach\nt, elbow, shoulder\n0, -0.3, 2.8\n0.4, -0.1, 2.6\n")
    p = cli("simulate", str(ROBOTS / "vsa_arm2.yaml"), "--trajectory", str(f), "--kp", "200", "--no-view", "--out", str(tmp_path / "r"))
    assert p.returncode == 0, p.stderr
    log = vsa_pin.SimLog.load(tmp_path / "r.npz")
    assert log.t[-1] == pytest.approx(1.4) and np.allclose(log.q_des[-1], [2.6, -0.1]) and np.allclose(log.q_des[0], [2.8, -0.3])


@pytest.mark.parametrize(("args", "message"), [
    (("--noise", "speed:1"), "--noise: unknown signal 'speed'; signals are: q, dq, theta, dtheta, tau"),
    (("--noise", "q"), "--noise: expected SIGNAL:STD, e.g. q:1e-4 (got 'q')"),
    (("--noise", "q:-1"), "Sensors noise['q'] must be ≥ 0"),
    (("--payload", "nowhere:1"), "nowhere"),
    (("--trajectory", "missing.csv"), "missing.csv: no such trajectory file"),
    (("--mass-scale", "0"), "mass_scale"),
])
def test_bad_reality_options_are_one_line_errors(args, message, cli):
    """Unknown signals, malformed pairs, negative noise, unknown frames, missing files: one error line, exit 1."""
    p = cli("simulate", str(ROBOTS / "vsa_arm2.yaml"), "--duration", "0.05", "--no-view", *args)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert message in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_delay_must_be_whole_cycles(cli):
    """--delay 1.5 is a command-line error (exit 2) saying what it expects."""
    p = cli("simulate", "panda", "--delay", "1.5", "--no-view")
    assert p.returncode == 2 and "expected a whole number of control cycles ≥ 0 (got '1.5')" in p.stderr


def test_sweep_writes_table_and_map_and_resumes(tmp_path, cli):
    """`vsa-pin sweep` runs the grid, writes the table and the map, refuses to overwrite, and --resume runs nothing more."""
    out, png = tmp_path / "s.csv", tmp_path / "map.png"
    args = ("sweep", str(ROBOTS / "vsa_arm2.yaml"), "--param", "kp=20:200:3", "--param", "perturbation.payload_mass=0,1",
            "--set", "perturbation.payload_frame=forearm", "--set", "q_des=2.0,-0.5", "--duration", "0.3", "--workers", "2")
    p = run(*args, "--out", str(out), "--plot", str(png))
    assert p.returncode == 0, p.stderr
    assert "sweep: 6 runs of link-side" in p.stdout and "status: ok 6" in p.stdout
    table = vsa_pin.sweeps.read_table(out)
    assert sorted(table["kp"].unique()) == [20.0, 110.0, 200.0] and len(table) == 6
    assert png.read_bytes()[:4] == b"\x89PNG"
    again = cli(*args, "--out", str(out))
    assert again.returncode == 1 and "exists; not overwritten (use --resume to finish it, or --force)" in again.stderr
    other = cli(*args[:-4], "--duration", "0.4", "--workers", "2", "--out", str(out), "--resume")
    assert other.returncode == 1 and "was written by another scenario or task" in other.stderr
    resumed = cli(*args, "--out", str(out), "--resume")
    assert resumed.returncode == 0 and vsa_pin.sweeps._journal_rows(tmp_path / "s.csv.journal.jsonl") == 6


def test_sweep_bad_param_is_one_line(cli):
    """A malformed --param or an unknown parameter name: one error line naming it, exit 1, before any run."""
    p = cli("sweep", "vsa_arm2", "--param", "kp=1:2")
    assert p.returncode == 1 and "--param kp: a range is START:STOP:COUNT, e.g. kp=5:200:12 (got '1:2')" in p.stderr
    q = cli("sweep", "vsa_arm2", "--param", "gain=1:2:3")
    assert q.returncode == 1 and "Scenario has no parameter 'gain'; parameters are: " in q.stderr
    assert len(q.stderr.strip().splitlines()) == 1 and "Traceback" not in q.stderr
