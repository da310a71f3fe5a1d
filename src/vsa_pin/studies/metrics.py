"""One run's numbers and verdict: :func:`summary` of a :class:`~vsa_pin.SimLog`.

Every metric reads the log alone (its arrays and ``meta``), so it applies to a saved log as
well as to a fresh one. Errors are e = q − q_d [rad] per joint; "the last input" is the end
of the last push, the last gain, target or σ change, or the end of a moving reference
q_d(t), whichever is later (the run's start if there is none).
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["BAND", "BAND_FLOOR", "TOLERANCE", "VERDICTS", "objects_touched", "summary"]

FloatArray = NDArray[np.float64]

TOLERANCE = 1e-3
"""Steady-state error [rad] within which a settled run is ``"converged"`` (else ``"offset"``)."""

BAND = 0.02
"""Settling band: this share of the step each joint made after the last input …"""

BAND_FLOOR = 1e-4
"""… and never narrower than this [rad], so a joint that hardly moves settles at once."""

VERDICTS = ("converged", "offset", "oscillating", "creeping", "too short to tell", "diverged", "stopped")
"""The values of ``summary(log)["verdict"]``."""

_TIMES = re.compile(r"\b(t|t1)=([-+0-9.eE]+)")


def _event_times(log: Any) -> tuple[list[float], list[float]]:
    """Absolute times [s] of the log's gain, target and σ changes, and of its pushes' ends
    (``meta["inputs"]``, times from the run's start; logs saved before it: read from ``meta["events"]``)."""
    t0 = float(log.t[0])
    inputs = log.meta.get("inputs")
    if isinstance(inputs, dict):
        return [t0 + float(t) for t in inputs.get("changes", ())], [t0 + float(b) for _, b in inputs.get("pushes", ())]
    changes, ends = [], []
    for text in log.meta.get("events", ()):
        times = dict(_TIMES.findall(str(text)))
        if "t1" in times:
            ends.append(t0 + float(times["t1"]))
        elif "t" in times:
            changes.append(t0 + float(times["t"]))
    return changes, ends


def _last_input(log: Any) -> float:
    """Time [s] of the last input: a push's end, a gain, target or σ change (the start if none)."""
    changes, ends = _event_times(log)
    last = max([float(log.t[0]), *changes, *ends])
    pushed = np.flatnonzero(np.abs(log.tau_ext).sum(axis=1) > 0)
    if pushed.size:
        last = max(last, float(log.t[min(pushed[-1] + 1, len(log.t) - 1)]))
    moved = np.flatnonzero(_target_moves(log))  # a reference q_d(t): its last move
    if moved.size:
        last = max(last, float(log.t[moved[-1] + 1]))
    return min(last, float(log.t[-1]))


def _target_moves(log: Any) -> NDArray[np.bool_]:
    """Per interval [tᵢ, tᵢ₊₁): whether q_d changed over it (a reference trajectory, a target change)."""
    qd = np.asarray(log.q_des, dtype=float)
    if len(qd) < 2:
        return np.zeros(0, dtype=bool)
    return np.any(np.abs(np.diff(qd, axis=0)) > 1e-12 * (1.0 + np.abs(qd[1:])), axis=1)


def _energy_decreasing(log: Any) -> bool | None:
    """Whether the controller's energy function did not rise (beyond 1e-9 of its scale) between inputs.

    (66) has V (28); (65) has V₁ (11) when its K_P is above the bound (``meta["energy"]``);
    other controllers have none (None).
    """
    name = log.meta.get("energy")
    if name not in ("V", "V1"):
        return None
    v = np.asarray(getattr(log, name), dtype=float)
    quiet = np.abs(log.tau_ext).sum(axis=1) == 0  # no push over [tᵢ, tᵢ₊₁)
    changes = [round(t, 12) for t in _event_times(log)[0]]
    ok = np.isfinite(v[:-1]) & np.isfinite(v[1:]) & quiet[:-1] & ~_target_moves(log)  # V is for a fixed q_d
    ok &= ~np.isin(np.round(log.t[1:], 12), changes) & ~np.isin(np.round(log.t[:-1], 12), changes)
    if not ok.any():
        return None
    rise = np.diff(v)[ok]
    return bool(rise.max() <= 1e-9 * max(1.0, float(np.nanmax(np.abs(v)))))


def summary(log: Any, tolerance: float = TOLERANCE) -> dict[str, Any]:
    """The metrics of one run, and a verdict.

    Keys:
        steady_state_error: max |e| [rad] over the last 10 % of the run (all joints).
        rms_error: √(mean e²) [rad] over the whole run and all joints.
        overshoot: max over joints of how far q went past its final value, in the direction
            it moved after the last input [rad] (0 if it never passed it).
        settling_time: time [s] after the last input until q enters, for good, the band of
            ±max(:data:`BAND` × step, :data:`BAND_FLOOR`) around its final value, step the
            change of q from the last input to the end (NaN if it never does).
        peak_deflection_ratio: max |θ − q| / max_deflection (NaN for logs without it).
        saturation_fraction: share of cycles with a motor at its torque limit or torque–speed line (0 when the
            run had no limits).
        peak_contact_force: the largest |force| [N] any environment object exerted on the arm,
            over every cycle (``contact_peak``; 0 without objects or contact).
        energy_decreasing: whether V (66), or V₁ (65) above its gain bound, never rose between
            inputs while q_d stood still; None for controllers without an energy function.
        verdict: by these rules, in order (:data:`VERDICTS`): ``"stopped"`` if the run ended early
            (``meta["stopped"]``); ``"diverged"`` if the state is not finite; ``"converged"`` if q
            settled (in the band over the last 10 % of the run) within ``tolerance`` [rad] of q_d, and
            ``"offset"`` if it settled farther from q_d. Otherwise the joints that left their band in
            the last 10 % decide, by their error after the last input: ``"diverged"`` if one moves
            away by a constant growth factor, as a growing exponential does (each quarter of that
            time farther than the one before by the same factor, within 25 %, of at least 1.26;
            a start from rest, as t² or t³, speeds up by a falling factor and is not one), or
            if one swings wider from part to part over at least three parts each as long as the
            slowest swing, ending more than twice as wide as the first part and wider than twice
            the band; ``"creeping"`` if every one drifts one way at a steady rate (no quarter of the
            drift more than twice another) since its last turn, for at least half the time after
            the last input; ``"too short to tell"`` if the time after the last input is shorter
            than the slowest swing (twice the longest stretch between the turns of a joint, so a
            swing not seen through once counts as slower than the time there was); else
            ``"oscillating"`` (still swinging at the end, not growing).
    """
    t = np.asarray(log.t, dtype=float)
    e = np.asarray(log.q, dtype=float) - np.asarray(log.q_des, dtype=float)
    n = len(t)
    tail = slice(min(n - 1, int(math.floor(0.9 * n))), n)
    finite = bool(np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.theta)))
    steady = float(np.max(np.abs(e[tail]))) if finite else math.inf
    rms = float(np.sqrt(np.mean(e**2))) if finite else math.inf
    start = int(np.searchsorted(t, _last_input(log) - 1e-12))
    q = np.asarray(log.q, dtype=float)
    final = q[-1]
    step = final - q[start]
    band = np.maximum(BAND * np.abs(step), BAND_FLOOR)
    direction = np.sign(step)
    overshoot = float(np.max(np.maximum(0.0, np.max((q[start:] - final) * direction, axis=0)))) if finite else math.inf
    outside = np.any(np.abs(q[start:] - final) > band, axis=1)
    if not finite:
        settling = math.nan
    elif not outside.any():
        settling = 0.0
    else:
        last_out = start + int(np.flatnonzero(outside)[-1])
        # leaving the band in the last 10 % of the run is not settling (the band is drawn round the last sample)
        settling = float(t[last_out + 1] - t[start]) if last_out + 1 < tail.start else math.nan
    limit = log.meta.get("max_deflection")
    peak = math.nan
    if limit is not None:
        deflection = getattr(log, "deflection_peak", None)  # the peaks between samples of a thinned log
        if deflection is None:
            deflection = np.abs(np.asarray(log.theta) - q)
        peak = float(np.max(np.asarray(deflection) / np.asarray(limit, dtype=float)))
    saturated = log.meta.get("saturated_cycles")
    saturation = 0.0 if saturated is None else float(saturated) / max(1, int(log.meta.get("cycles", n - 1)))
    restless = np.any(np.abs(q[tail] - final) > band, axis=0)  # the joints that leave their band in the last 10 %
    verdict = _verdict(log, finite, e[start:], band, restless, steady, tolerance)
    return {
        "steady_state_error": steady,
        "rms_error": rms,
        "overshoot": overshoot,
        "settling_time": settling,
        "peak_deflection_ratio": peak,
        "saturation_fraction": saturation,
        "peak_contact_force": _peak_contact(log),
        "energy_decreasing": _energy_decreasing(log) if finite else None,
        "verdict": verdict,
    }


def _peak_contact(log: Any) -> float:
    """max |F| [N] over objects and cycles (0 for logs without contact arrays or objects)."""
    peak = getattr(log, "contact_peak", None)
    return float(np.max(peak)) if peak is not None and np.size(peak) else 0.0


def objects_touched(log: Any) -> dict[str, float]:
    """The environment objects that touched the arm during the run, each with the largest force [N] it exerted
    (``contact_peak``), in the log's order (``meta["contact_objects"]``); objects that never touched are left out."""
    names = list(log.meta.get("contact_objects", ()))
    peak = getattr(log, "contact_peak", None)
    if not names or peak is None or not np.size(peak):
        return {}
    largest = np.max(np.asarray(peak, dtype=float), axis=0)
    return {name: float(f) for name, f in zip(names, largest) if f > 0.0}


def _swing(e: FloatArray) -> FloatArray:
    """Per joint, the peak-to-peak of e about its straight-line trend: how much it swings, not how far it drifts."""
    x = np.linspace(-1.0, 1.0, len(e))
    slope = (x @ (e - e.mean(axis=0))) / (x @ x)
    return np.ptp(e - e.mean(axis=0) - np.outer(x, slope), axis=0)


def _reversals(x: FloatArray) -> tuple[list[int], int]:
    """Where x turns back, as sample indices: each extreme that x then retreats from by more than a quarter of the
    leg that led to it (and by over 1e-3 of its whole range), so ripples on a drift are not turns while a swing
    that grows, or one that decays by less than a factor 4 each half, is followed to its end; and the extreme of
    the last leg (where x may be turning, not yet known)."""
    if len(x) < 3:
        return [], len(x) - 1
    slope = np.sign(np.diff(x))
    moving = np.flatnonzero(slope != 0)
    candidates = moving[np.flatnonzero(np.diff(slope[moving]) != 0) + 1] if moving.size else moving  # local extremes
    floor = 1e-3 * float(np.ptp(x))
    xs = x.tolist()  # plain floats: the loop below reads them one by one
    out: list[int] = []
    anchor, ext, direction = 0, 0, 0.0  # the last turn (or the start), the current leg's extreme and direction
    for i in [*candidates.tolist(), len(xs) - 1]:
        v = xs[i]
        if direction == 0.0:  # the first leg: its direction once x has left the start
            if abs(v - xs[0]) > floor:
                direction, ext = (1.0 if v > xs[0] else -1.0), i
            continue
        if (v - xs[ext]) * direction > 0:
            ext = i
        elif abs(v - xs[ext]) > max(floor, 0.25 * abs(xs[ext] - xs[anchor])):
            out.append(ext)
            anchor, ext, direction = ext, i, -direction
    return out, (ext if direction else len(xs) - 1)


def _steady(x: FloatArray) -> bool:
    """Whether x moves one way at a steady rate: every quarter moves it the same way, none more than twice another."""
    if len(x) < 8:
        return False
    ends = np.linspace(0, len(x) - 1, 5).round().astype(int)
    legs = np.diff(x[ends])
    return bool(np.all(legs > 0) or np.all(legs < 0)) and float(np.max(np.abs(legs))) <= 2.0 * float(np.min(np.abs(legs)))


def _runaway(x: FloatArray, band: float) -> bool:
    """Whether x moves away by a constant growth factor, as a growing exponential does: each quarter moves it farther
    than the one before by the same factor (within 25 %), at least 1.26 (so the last quarter over twice the first).
    A motion starting from rest (t², t³, cosh) speeds up by a falling factor: it is not a runaway yet."""
    if len(x) < 8:
        return False
    ends = np.linspace(0, len(x) - 1, 5).round().astype(int)
    legs = np.diff(x[ends]) * np.sign(x[-1] - x[0])
    if not np.all(legs > 0) or abs(x[-1] - x[0]) <= 2.0 * band:
        return False
    factors = legs[1:] / legs[:-1]
    return bool(factors.min() >= 1.26 and factors.max() <= 1.25 * factors.min())


def _motion(t: FloatArray, e: FloatArray) -> tuple[str, float]:
    """How one joint moves after the last input: ``("creep", 0)`` if it drifts one way at a steady rate since its last
    turn (for at least half the time), else ``("swing", P)`` with P the slowest swing it allows: twice the longest
    stretch without a turn (a half swing never lasts longer than that), so P > the time means a swing not yet seen through."""
    turns, reach = _reversals(e)
    tail = turns[-1] if turns else 0
    if t[-1] - t[tail] >= 0.5 * (t[-1] - t[0]) and _steady(e[tail:]):
        return "creep", 0.0
    marks = [0, *turns, max(reach, tail)]
    return "swing", 2.0 * float(np.max(np.diff(t[marks])))


def _verdict(log: Any, finite: bool, e: FloatArray, band: FloatArray, restless: NDArray[np.bool_], steady: float, tolerance: float) -> str:
    """The verdict (``summary``'s rules) from the error ``e`` [rad] after the last input and the joints ``restless`` in the last 10 %."""
    if log.meta.get("stopped"):
        return "stopped"
    if not finite:
        return "diverged"
    if not restless.any():
        return "converged" if steady <= tolerance else "offset"
    if len(e) < 8:  # the run ended at (or just after) its last input
        return "too short to tell"
    t = np.asarray(log.t, dtype=float)[len(log.t) - len(e):]
    span = float(t[-1] - t[0])
    joints = np.flatnonzero(restless)
    if any(_runaway(e[:, j], float(band[j])) for j in joints):
        return "diverged"
    kinds = {int(j): _motion(t, e[:, j]) for j in joints}
    swinging = [j for j, (kind, _) in kinds.items() if kind == "swing"]
    if not swinging:
        return "creeping"
    period = max(kinds[j][1] for j in swinging)  # the slowest swing
    if span < period:
        return "too short to tell"
    parts = min(4, int(span // period))  # as many parts as whole slowest swings, up to four
    if parts >= 3:
        cut = np.linspace(0, len(e), parts + 1).round().astype(int)
        swings = np.stack([_swing(e[cut[k] : cut[k + 1]]) for k in range(parts)])[:, swinging]
        growing = np.all(np.diff(swings, axis=0) > 0, axis=0)  # every part swings wider than the one before
        if np.any(growing & (swings[-1] > 2.0 * swings[0]) & (swings[-1] > 2.0 * band[swinging])):
            return "diverged"
    return "oscillating"
