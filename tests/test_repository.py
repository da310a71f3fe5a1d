"""The repository's promises: the README's commands, CI running the test command, the example."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from .helpers import ROOT


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.strip()]


def test_ci_runs_the_readme_test_command():
    """.ci/run runs exactly the README's second command, the one that installs and runs the tests."""
    install_and_test = readme_commands()[1]
    assert "pytest" in install_and_test
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert ci[-1] == install_and_test
    assert sum("pytest" in line for line in ci if not line.startswith("#")) == 1


def test_main_job_is_the_demo():
    """The README's first command installs and runs `vsa-pin demo` (tested in test_cli)."""
    assert readme_commands()[0].endswith("pip install . && vsa-pin demo")


def test_panda_example_runs(tmp_path):
    """examples/panda_demo.py runs, reports q̄ and the simulation, and plots the links' swing."""
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "panda_demo.py"), "--duration", "0.2", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300, check=True,
    ).stdout
    assert "conditions (7), (8): hold" in out
    assert "Newton iterations" in out and "x real time" in out
    assert f"plot in {tmp_path / 'panda_demo.png'}" in out and (tmp_path / "panda_demo.png").read_bytes()[:4] == b"\x89PNG"


def test_demo_reports_bad_spec_without_traceback(tmp_path, example):
    """A broken spec makes the demo print one error line and exit non-zero, no traceback."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("urdf: example-robot-data:panda\njoints: {panda_joint9: {}}\n")
    code, _, err = example("panda_demo.py", "--spec", str(bad))
    assert code == 2
    assert "Traceback" not in err
    assert err.strip().startswith(f"error: {bad}: joints: unknown joint 'panda_joint9'")


def test_every_package_exports_a_sorted_all():
    """Each vsa_pin module re-exports a sorted __all__ whose names all exist."""
    import importlib
    import pkgutil

    import vsa_pin

    names = ["vsa_pin"] + [m.name for m in pkgutil.walk_packages(vsa_pin.__path__, "vsa_pin.") if m.name.split(".")[-1] not in {"cli", "viewer", "plotting"}]
    for name in names:
        mod = importlib.import_module(name)
        exported = list(getattr(mod, "__all__", []))
        assert exported == sorted(exported), name
        for item in exported:
            assert hasattr(mod, item), f"{name}.{item}"


def test_paper_examples_run(tmp_path, example):
    """The Fig. 6 and Fig. 7 scripts run (shortened) and write their PNGs into a folder they create."""
    folder = tmp_path / "new" / "figs"
    for script, args in (("paper_fig6.py", ["--duration", "3.6"]), ("paper_fig7.py", ["--duration", "1.5"]),
                         ("paper_fig1_3.py", []), ("paper_fig5.py", ["--duration", "1"])):
        code, out, err = example(script, "--out", str(folder), *args)
        assert code == 0 and "plot" in out, (script, err)
    assert "note: --duration 1: paper_fig5.py simulates nothing; it has no effect" in err
    for name in ("fig6a.png", "fig6b.png", "fig6c.png", "fig7.png", "fig1.png", "fig5.png"):
        assert (folder / name).read_bytes()[:4] == b"\x89PNG"


EXAMPLES = sorted(p.name for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("_"))


def test_every_example_takes_the_shared_options(capsys, monkeypatch):
    """Each example's --help lists --no-view, --duration and --out, as examples/README.md promises."""
    import runpy

    import pytest

    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    assert len(EXAMPLES) >= 17
    for script in EXAMPLES:
        monkeypatch.setattr(sys, "argv", [script, "--help"])
        with pytest.raises(SystemExit) as done:
            runpy.run_path(str(ROOT / "examples" / script), run_name="__main__")
        text = capsys.readouterr().out
        assert done.value.code == 0, script
        for flag in ("--no-view", "--duration S", "--out DIR"):
            assert flag in text, (script, flag)


def test_example_outputs_are_checked_before_the_run(tmp_path, capsys, monkeypatch):
    """A file in place of --out, a --table of another type, a bad --duration or --dt: one error line, exit 2, before anything runs."""
    import pytest

    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    import panda_demo
    import sweep_maps

    taken = tmp_path / "taken"
    taken.write_text("mine")
    (tmp_path / "sweep_maps.png").mkdir()
    cases = [
        (sweep_maps.main, ["--out", str(taken)], f"--out: {taken} exists and is not a folder; --out names the folder the outputs go into"),
        (sweep_maps.main, ["--out", str(tmp_path)], f"--out: {tmp_path / 'sweep_maps.png'} is a folder; the script writes a file of that name"),
        (sweep_maps.main, ["--table", str(tmp_path / "t.txt")], f"--table {tmp_path / 't.txt'}: unsupported file type '.txt'; --table writes: .parquet, .csv"),
        (sweep_maps.main, ["--table", str(taken / "t.csv")], f"--table: {taken} exists and is not a folder"),
        (panda_demo.main, ["--dt", "0", "--out", str(tmp_path / "a")], "--dt 0: must be > 0 s and at most --duration (3 s)"),
        (panda_demo.main, ["--duration", "nan"], "argument --duration: must be a finite number of seconds > 0 (got 'nan')"),
    ]
    for main, argv, message in cases:
        with pytest.raises(SystemExit) as done:
            main(argv)
        err = capsys.readouterr().err
        assert done.value.code == 2, argv
        assert err.splitlines() == [f"{Path(sys.argv[0]).name}: error: {message} (see {Path(sys.argv[0]).name} --help)"], argv
    assert taken.read_text() == "mine" and not (tmp_path / "a").exists()


def test_sweep_maps_writes_into_new_folders(tmp_path, monkeypatch):
    """sweep_maps.py on a small grid creates the missing folders of --out and --table and writes the map and the table there."""
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    import sweep_maps

    import vsa_pin

    out, table = tmp_path / "maps" / "new", tmp_path / "tables" / "new" / "cells.csv"
    assert sweep_maps.main(["--duration", "0.05", "--kp", "300", "--payload", "0", "--workers", "1",
                            "--out", str(out), "--table", str(table)]) == 0
    assert (out / "sweep_maps.png").read_bytes()[:4] == b"\x89PNG"
    df = vsa_pin.sweeps.read_table(table)
    assert len(df) == 3 and df["status"].eq("ok").all() and set(df["controller"]) == set(sweep_maps.CONTROLLERS)


def test_contact_press_says_the_depth_it_commands():
    """contact_press.py's docstring and examples/README.md give the commanded depth its code uses (1 cm past the top)."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import contact_press as ex
    finally:
        sys.path.remove(str(ROOT / "examples"))
    depth = f"{100 * ex.DEPTH:g} cm"
    assert depth == "1 cm"
    assert f"aim {depth} below its top" in " ".join(ex.__doc__.split())
    assert f"{depth} past the top" in (ROOT / "examples" / "README.md").read_text()


def test_reality_examples_run(tmp_path, example):
    """The Fig. 6 reality rerun, the damping comparison (shortened) and the Panda reach write their PNGs; the reach's error falls as K_P rises."""
    for script, args in (("paper_fig6_reality.py", ["--duration", "1.0"]), ("link_damping.py", ["--duration", "1.0"]),
                         ("cartesian_push.py", ["--duration", "1.5"]),
                         ("panda_reach.py", ["--duration", "2.5"])):
        code, out, err = example(script, "--out", str(tmp_path), *args)
        assert code == 0 and "plot in" in out, (script, err)
    assert (tmp_path / "fig6_reality.png").read_bytes()[:4] == b"\x89PNG" and (tmp_path / "panda_reach.png").stat().st_size > 1000
    assert (tmp_path / "link_damping.png").read_bytes()[:4] == b"\x89PNG" and (tmp_path / "cartesian_push.png").is_file()
    worst = [float(line.split("max ")[1].split(" rad")[0]) for line in out.splitlines() if line.startswith("K_P")]
    assert len(worst) == 2 and worst[1] < 0.5 * worst[0]


def test_contact_examples_show_what_their_docs_say(tmp_path, example):
    """Pressing: both controllers' steady force is the series statics within 2 %; the swing into a wall: soft σ lowers the impact peak by over 10 %."""
    runs = {}
    for script in ("contact_press.py", "contact_collision.py"):
        code, runs[script], err = example(script, "--out", str(tmp_path))
        assert code == 0, (script, err)
    press = [float(line.split("statics predict ")[1].split("(")[1].split(" %")[0]) for line in runs["contact_press.py"].splitlines()
             if "statics predict" in line]
    assert len(press) == 2 and max(press) < 2.0
    lower = [line for line in runs["contact_collision.py"].splitlines() if line.startswith("the soft springs lower")]
    assert len(lower) == 1 and int(lower[0].split("by ")[1].split(" %")[0]) > 10
    assert (tmp_path / "contact_press.png").read_bytes()[:4] == b"\x89PNG" and (tmp_path / "contact_collision.png").is_file()


def test_fig6_under_reality_shows_what_its_doc_says():
    """Fig. 6 rerun on the heavier arm: (66) holds the offset the statics predict (mean over 6–8 s, to 5 mrad); (67) is switched off sooner; (65) falls at K_P 20."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import paper_fig6_reality as ex
    finally:
        sys.path.remove(str(ROOT / "examples"))
    offsets = ex.predicted_offsets()
    real = ex.run("b", True, 8.0)
    window = (real.t > 6.0) & (real.t <= 8.0)
    assert np.max(np.abs(np.mean(real.q[window] - ex.fig6.Q_DES, axis=0) - offsets[200.0])) < 5e-3
    assert np.max(np.abs(offsets[200.0])) > 0.04 and np.max(np.abs(offsets[20.0])) > 0.4
    ideal_c, real_c = ex.run("c", False, 5.0), ex.run("c", True, 5.0)
    assert real_c.meta["stopped"] and ideal_c.meta["stopped"] and real_c.t[-1] < ideal_c.t[-1] - 1.0
    fallen = ex.run("a", True, 10.0)  # 2 s after the switch to K_P 20: fallen by 9 s, and down for the rest of the 16 s
    assert np.max(np.abs(fallen.q[-1] - ex.fig6.Q_DES)) > 1.0


def test_sweep_maps_show_what_their_doc_says():
    """On a small grid: (66) never fails, (65) below its gain bound misses q_d even without payload, (67) fails above the springs' stiffness."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import sweep_maps as ex
    finally:
        sys.path.remove(str(ROOT / "examples"))
    tables = ex.run(4.0, kp=[15.0, 60.0, 300.0], payload=[0.0, 1.0])
    failed = {c: df["status"].ne("ok") | df["verdict"].isin(["stopped", "diverged"]) for c, df in tables.items()}
    assert not failed["link-side"].any()
    pd67 = tables["link-pd"]
    assert failed["link-pd"][pd67["kp"] == 300.0].all() and not failed["link-pd"][pd67["kp"] == 60.0].any()
    bare = tables["motor-pd"].query("`perturbation.payload_mass` == 0").set_index("kp")["steady_state_error"]
    assert bare[15.0] > 0.02 and bare[15.0] > 100 * bare[60.0]


def test_docs_build_without_warnings(tmp_path):
    """The documentation, API reference from the docstrings included, builds with mkdocs --strict."""
    import importlib.util

    import pytest

    if importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None:
        pytest.skip("mkdocs and mkdocstrings are not installed (pip install '.[test]')")
    p = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    assert "solve_qbar" in (tmp_path / "site" / "api" / "index.html").read_text()


ARMS = ["panda", "ur5", "ur10", "kinova", "z1", "so101"]


@pytest.mark.parametrize("arm", ARMS)
def test_arm_examples_run(tmp_path, arm, example):
    """Each arm's example runs headless (shortened), reports the conditions holding, and writes its PNG."""
    code, out, err = example(f"{arm}.py", "--no-view", "--duration", "1.2", "--out", str(tmp_path))
    assert code == 0, err[-2000:]
    assert "conditions (7), (8) hold" in out, arm
    assert (tmp_path / f"{arm}.png").read_bytes()[:4] == b"\x89PNG", arm


def test_mypy_finds_no_error_in_src():
    """mypy type-checks src/ with no error (and no blanket ignore of untyped functions)."""
    import subprocess
    import sys

    src = ROOT / "src" / "vsa_pin"
    assert not [p for p in src.rglob("*.py") if "ignore[no-untyped-def]" in p.read_text()]
    p = subprocess.run([sys.executable, "-m", "mypy", str(src)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr


def test_stiffness_motor_examples_show_what_their_docs_say(tmp_path, example):
    """The reach stiffens both joints over 4x and ends on its targets; a stiffness step settles within [T_min, 3 T_min], the weak motor later, and a too weak one is refused."""
    code, out, err = example("via_reach.py", "--out", str(tmp_path))
    assert code == 0 and (tmp_path / "via_reach.png").read_bytes()[:4] == b"\x89PNG", err
    q_err = float(out.split("final |q − q_d| ")[1].split(" rad")[0])
    s_err = float(out.split("final |s − s_d| ")[1].split(" rad")[0])
    ratios = [float(line.rsplit("(", 1)[1].split("x)")[0]) for line in out.splitlines() if "stiffness K" in line]
    assert q_err < 0.05 and s_err < 0.01 and len(ratios) == 2 and min(ratios) > 4, out
    code, out, err = example("via_stiffness_time.py", "--out", str(tmp_path))
    assert code == 0 and (tmp_path / "via_stiffness_time.png").is_file(), err
    settle = {line.split()[0]: (float(line.split("settles in ")[1].split(" ms")[0]), float(line.split("(")[2].split(" T_min")[0]))
              for line in out.splitlines() if "settles in" in line}
    assert set(settle) == {"strong", "weak"} and all(1.0 <= r <= 3.0 for _, r in settle.values()), out
    assert settle["weak"][0] > settle["strong"][0]
    assert "a 60 N m stiffness motor: refused before the run: panda_joint1_sigma: its torque limit 60 N m cannot move sigma" in out
