"""The figures of a log and of a sweep: styles that stay apart, titles, energy curves, axes with units."""

from __future__ import annotations

import re

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin.plotting import joint_style, plot_log, sweep_map, tick_labels

pytestmark = pytest.mark.usefixtures("backend")


def _short(robot, controller, duration=0.02):  # type: ignore[no-untyped-def]
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset(robot.default_pose())
    return vsa_pin.simulate(plant, controller, duration, 1000.0, progress=False)


def test_joint_styles_stay_apart_beyond_ten_joints():
    """The first 80 joints get 80 distinct (colour, marker) styles: ten colours, then a marker per round of ten."""
    styles = {(s["color"], s.get("marker")) for s in map(joint_style, range(80))}
    assert len(styles) == 80
    assert joint_style(3) == {"color": "C3"} and joint_style(13)["color"] == "C3" and joint_style(13)["marker"] == "o"


def test_torque_legend_of_a_fifteen_joint_arm_has_distinct_entries():
    """On Baxter (15 joints) the torque panel's legend shows one entry per joint, no two alike in colour and marker."""
    import matplotlib.pyplot as plt

    robot = vsa_pin.load_robot("baxter")
    log = _short(robot, C.LinkSideController(robot, 50.0, 2.0, robot.default_pose()), 0.01)
    fig = plot_log(log, energies=False)
    panel = next(ax for ax in fig.axes if ax.get_ylabel() == "torque [N m]")
    handles = [h for h in panel.get_legend().legend_handles if h.get_label() in robot.joint_names]
    assert [h.get_label() for h in handles] == list(robot.joint_names)
    assert len({(str(h.get_color()), str(h.get_marker())) for h in handles}) == 15
    plt.close(fig)


def test_coinciding_energies_are_said_to_coincide():
    """Where V (28) and V₁ (11) coincide the energy panel draws one line labelled as both; where they differ, V solid and V₁ dashed."""
    import matplotlib.pyplot as plt

    from .helpers import pendulum

    robot = pendulum(20.0)
    log = _short(robot, C.LinkSideController(robot, 5.0, 0.5, [0.3]), 0.2)
    fig = plot_log(log)
    labels = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    v, v1 = log.V - np.nanmin(log.V), log.V1 - np.nanmin(log.V1)
    span = max(np.ptp(v), np.ptp(v1))
    if np.max(np.abs(v - v1)) <= 5e-3 * span:
        assert labels == ["V (28) − min = V₁ (11) − min (they coincide)"]
    else:
        assert labels == ["V (28) − min", "V₁ (11) − min"]
        assert [line.get_linestyle() for line in fig.axes[-1].get_lines()] == ["-", "--"]
    plt.close(fig)
    log.V1[:] = log.V  # the same curve: said once
    fig = plot_log(log)
    assert [t.get_text() for t in fig.axes[-1].get_legend().get_texts()] == ["V (28) − min = V₁ (11) − min (they coincide)"]
    assert len(fig.axes[-1].get_lines()) == 1
    plt.close(fig)


def test_cartesian_title_names_its_stiffnesses_once(panda):
    """The Cartesian controller's figure title names it once and shows K_x and the posture stiffness K_n, not "K_P"."""
    import matplotlib.pyplot as plt

    probe = C.CartesianImpedanceController(panda, "panda_hand", (500.0, 50.0), 3.0, np.eye(4))
    ctrl = C.CartesianImpedanceController(panda, "panda_hand", (500.0, 50.0), 3.0, probe.pose(panda.default_pose()), 10.0)
    fig = plot_log(_short(panda, ctrl))
    title = fig._suptitle.get_text()
    assert title == "CartesianImpedanceController, K_x = 500 N/m, 50 N m/rad, posture K_n = 10 N m/rad"
    plt.close(fig)
    from .helpers import pendulum

    robot = pendulum(20.0)
    fig = plot_log(_short(robot, C.LinkSideController(robot, 5.0, 0.5, [0.1])))
    assert fig._suptitle.get_text() == "LinkSideController (66), K_P = 5 N m/rad"
    plt.close(fig)


def test_tick_labels_share_one_format():
    """An axis's ticks share one format: whole numbers plain, fractions with common decimals, wide ranges all scientific."""
    assert tick_labels([10, 20, 50, 100, 1000]) == ["10", "20", "50", "100", "1000"]
    assert tick_labels([0.0, 0.25, 0.5]) == ["0.00", "0.25", "0.50"]
    assert tick_labels([0.5, 1.0, 1.5]) == ["0.5", "1.0", "1.5"]
    assert tick_labels([0.001, 0.01, 0.1, 1.0]) == ["1e-03", "1e-02", "1e-01", "1e+00"]
    assert tick_labels([1.5e-4, 3e-4]) == ["1.5e-04", "3.0e-04"]
    assert tick_labels(["[1, 2]", "[3, 4]"]) == ["[1, 2]", "[3, 4]"]


def test_sweep_map_axes_carry_units():
    """A sweep map labels its axes and colour bar with the columns' units, and its ticks in one format."""
    import matplotlib.pyplot as plt
    import pandas as pd

    rows = [
        {"kp": kp, "perturbation.payload_mass": m, "steady_state_error": 1e-3 * (1 + m) / kp, "verdict": "converged", "status": "ok"}
        for kp in (10, 20, 50, 100, 1000) for m in (0.0, 0.25, 0.5)
    ]
    ax = sweep_map(pd.DataFrame(rows), "kp", "perturbation.payload_mass")
    assert ax.get_xlabel() == "kp [N m/rad]" and ax.get_ylabel() == "perturbation.payload_mass [kg]"
    assert ax.figure.axes[-1].get_ylabel() == "steady_state_error [rad]"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["10", "20", "50", "100", "1000"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["0.00", "0.25", "0.50"]
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape("sweep_map: the table has no column 'kd'")):
        sweep_map(pd.DataFrame(rows), "kd", "kp")
    plt.close(ax.figure)


def test_log_and_sweep_summaries_render_as_html():
    """A SimLog shows in a notebook as a short HTML table (controller, time, verdict, metrics with units); a sweep's table as counts and ranges."""
    import pandas as pd

    from vsa_pin.plotting import sweep_summary

    from .helpers import pendulum

    robot = pendulum(20.0)
    log = _short(robot, C.LinkSideController(robot, 5.0, 0.5, [0.1]), 0.05)
    page = log._repr_html_()
    assert page.startswith("<table><caption") and "LinkSideController (66)" in page
    assert "<th style=\"text-align: left\">verdict</th>" in page and " rad</td>" in page
    table = pd.DataFrame({"kp": [5.0, 10.0], "seed": [1, 2], "steady_state_error": [1e-3, 2e-3], "status": ["ok", "error"],
                          "verdict": ["converged", "error"]})
    summary = sweep_summary(table)
    assert dict(summary.rows) == {
        "rows": "2", "status": "ok: 1, error: 1", "verdict": "converged: 1, error: 1", "kp [N m/rad]": "5.0, 10.0",
        "steady_state_error": "0.001 … 0.002 rad (median 0.0015 rad)",
    }
    assert "<b>sweep</b>" in summary._repr_html_() and repr(summary).startswith("sweep\n  rows")
