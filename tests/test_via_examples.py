"""The claims of the examples on robots with stiffness motors or motor pairs, checked by running the scripts."""

from __future__ import annotations

import re

import pytest


def _numbers(pattern: str, text: str) -> list[tuple[float, ...]]:
    """Every match of ``pattern`` in ``text``, its groups as floats."""
    return [tuple(float(g) for g in m.groups()) for m in re.finditer(pattern, text)]


def test_softening_before_an_impact_at_the_same_speed_lowers_the_impact_and_the_later_force_peak(example, tmp_path):  # type: ignore[no-untyped-def]
    """examples/via_safety.py: at speeds within 3 %, σ lowered before contact gives a lower impact peak (below the links' own estimate) and a lower later peak than staying stiff."""
    code, out, err = example("via_safety.py", "--out", str(tmp_path))
    assert code == 0, err
    ((t_min, t_soft),) = _numbers(r"T_min = ([\d.]+) ms .*?at t = ([\d.]+) ms", out)
    ((t_contact,),) = _numbers(r"contact expected at t = ([\d.]+) ms", out)
    assert 0 < t_min and t_soft == pytest.approx(t_contact - 3 * t_min, abs=0.2)
    (v_stiff, sigma_stiff), (v_soft, sigma_soft) = _numbers(r"reaches the pad at ([\d.]+) rad/s .*? sigma ([\d.]+), [\d.]+ rad", out)
    assert v_soft == pytest.approx(v_stiff, rel=0.03)  # the same speed
    assert sigma_stiff == pytest.approx(0.5, abs=1e-3) and sigma_soft < 0.01  # softened before contact
    ((low_stiff,), (low_soft,)) = _numbers(r"sigma within \[(-?[\d.]+), [\d.]+\] rad", out)
    assert low_stiff > 0.45 and low_soft >= 0.0  # the stiff run stays stiff through the impact
    (impact_stiff, later_stiff), (impact_soft, later_soft) = _numbers(r"impact peak ([\d.]+) N .*?later peak ([\d.]+) N", out)
    (links_stiff, rigid_stiff), (links_soft, rigid_soft) = _numbers(r"([\d.]+) N with the links alone .*?, ([\d.]+) N with the motors", out)
    assert impact_soft < 0.9 * impact_stiff and later_soft < 0.75 * later_stiff
    assert impact_soft < links_soft < rigid_soft  # soft: below a mass of the links alone on the pad
    assert links_stiff < impact_stiff < rigid_stiff  # stiff: part of the motors' inertia joins the impact
    assert later_stiff < impact_stiff and later_soft < impact_soft
    assert (tmp_path / "via_safety.png").read_bytes()[:4] == b"\x89PNG"


def test_via_safety_refuses_a_duration_that_ends_before_the_impact(example, tmp_path):  # type: ignore[no-untyped-def]
    """examples/via_safety.py with --duration shorter than the contact and its impact: one error line, exit status 2, nothing run."""
    code, out, err = example("via_safety.py", "--duration", "0.05", "--out", str(tmp_path))
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.strip() == ("via_safety.py: error: --duration 0.05: the arm reaches the pad at 75 ms and the impact lasts about "
                           "0.1 s; give at least 0.2 s (see via_safety.py --help)")


def test_a_stiffness_profile_throws_faster_than_the_best_constant_stiffness(example, tmp_path):  # type: ignore[no-untyped-def]
    """examples/via_throw.py --quick: soft then stiff beats the best constant σ by over 5 %; the constant throw exceeds v_max yet stays below the drive's power bound √(τ_max v_max t / 2I), and no throw's link holds more energy than the motors put in."""
    code, out, err = example("via_throw.py", "--quick", "--out", str(tmp_path))
    assert code == 0, err
    ((ratio,),) = _numbers(r"ratio ([\d.]+) ", out)
    ((v_const, t_const, bound),) = _numbers(r"best constant: sigma [\d.]+ rad, peak ([\d.]+) rad/s = [\d.]+ v_max at t = (\d+) ms; "
                                            r"the drive's line bounds it by ([\d.]+) rad/s", out)
    ((v_prof,),) = _numbers(r"stiffness profile .*: peak ([\d.]+) rad/s", out)
    assert ratio > 1.05 and v_prof / v_const == pytest.approx(ratio, abs=2e-3)
    inertia = 1.0 * 0.5**2 + 1e-4  # the pendulum's link about its axis [kg m^2] (robots/pendulum.urdf)
    assert bound == pytest.approx((20.0 * 4.0 * t_const * 1e-3 / (2 * inertia)) ** 0.5, abs=2e-2)
    assert 4.0 < v_const < bound  # faster than a rigid arm's v_max, slower than the drive's line allows
    works = _numbers(r"work to the peak ([-\d.]+) J by the position motor, ([-\d.]+) J by the stiffness motor; "
                     r"the link's kinetic energy there ([\d.]+) J", out)
    assert len(works) == 2
    for position, stiffness, kinetic in works:
        assert kinetic <= position + stiffness + 0.02  # no damping: the work is in the link, the motors and the spring
    assert works[0][1] == pytest.approx(0.0, abs=0.05) and works[1][1] > 1.0  # held σ costs no work; stiffening a loaded spring does
    assert (tmp_path / "via_throw.png").read_bytes()[:4] == b"\x89PNG"
