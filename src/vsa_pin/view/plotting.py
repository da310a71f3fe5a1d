"""Matplotlib figures of a :class:`~vsa_pin.SimLog` (optional: ``pip install matplotlib``)."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import VsaPinError

__all__ = ["FAILED", "MARKERS", "Summary", "UNITS", "UNSETTLED", "joint_style", "log_summary", "plot_formats", "plot_log", "sweep_map", "sweep_summary", "tick_labels"]

MARKERS = (None, "o", "s", "^", "v", "D", "x", "+")
"""Markers that tell apart joints beyond the 10 colours: joint k draws colour k mod 10 with marker k // 10."""

UNITS: dict[str, str] = {
    "kp": "N m/rad", "kd": "N m s/rad", "duration": "s", "control_rate": "Hz", "log_rate": "Hz",
    "torque_feedback": "kg m²", "plant.dt": "s", "plant.atol": "–", "plant.rtol": "–",
    "perturbation.payload_mass": "kg", "perturbation.mass_scale": "–", "perturbation.motor_inertia_scale": "–",
    "perturbation.stiffness_scale": "–", "perturbation.sigma_offset": "–", "sensors.delay": "cycles",
    "seed": "–", "steady_state_error": "rad", "rms_error": "rad", "overshoot": "rad", "settling_time": "s",
    "peak_deflection_ratio": "–", "saturation_fraction": "–", "peak_contact_force": "N", "wall_time": "s",
}
"""Units of the parameters and metrics of a sweep's table, for axis labels ("–": a ratio or a count)."""


def _pyplot() -> Any:
    try:
        import matplotlib

        if matplotlib.get_backend().lower() not in {"agg", "module://matplotlib_inline.backend_inline"}:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise VsaPinError("plots need matplotlib: pip install matplotlib") from None
    return plt


def plot_formats() -> tuple[str, ...]:
    """File suffixes (without the dot) that :func:`plot_log` can write: matplotlib's formats."""
    _pyplot()
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def plot_log(
    log: Any,
    path: str | Path | None = None,
    joints: Sequence[str] | None = None,
    title: str | None = None,
    feedback: str | None = None,
    energies: bool = True,
) -> Any:
    """Plot a run: link position q, target q_d and the feedback variable per joint, the
    commands, the contact forces (when the arm touched the environment), and the energies
    V (28), V₁ (11), H (39); saved as PNG if ``path`` is given.

    The contact panel (only for a run with contact) shows |F| [N] per object that was
    touched, and faintly the largest |F| between thinned samples (``contact_peak``) where
    it differs.

    Args:
        log: The :class:`~vsa_pin.SimLog`.
        path: Where to write the PNG (its folder must exist).
        joints: Joints to show (default all).
        title: Figure title (default the controller).
        feedback: ``"theta"``, ``"qbar"`` or ``"q"``: the variable the controller feeds
            back, drawn dashed beside q (default q̄ when logged).
        energies: Add the energy panel.

    Returns:
        The matplotlib figure (``matplotlib.figure.Figure``).
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D

    names = list(log.joint_names) or [f"joint {i}" for i in range(log.q.shape[1])]
    chosen = list(joints) if joints is not None else names
    missing = [j for j in chosen if j not in names]
    if missing:
        raise VsaPinError(f"unknown joint '{missing[0]}'; joints are: {', '.join(names)}")
    cols = [names.index(j) for j in chosen]
    kinds = list(log.meta.get("joint_kinds") or ["revolute"] * len(names))
    prismatic = [kinds[c] == "prismatic" for c in cols]
    if feedback is None:
        feedback = "qbar" if not np.isnan(log.qbar).all() else "theta"
    labels = {"theta": "θ (motor)", "qbar": "q̄ (link-side equivalent)", "q": "q (link)"}
    contact = _contact_norms(log)
    motors = _joint_motors(log, names)  # per joint, its motors' columns (None: one motor per joint, column = joint)
    stiff = [] if motors is None else [c for c in cols if len(motors[c]) > 1]  # joints whose σ is a state: a σ panel
    rows = len(cols) + 1 + int(bool(stiff)) + int(contact is not None) + int(energies)
    fig, axes = plt.subplots(rows, 1, figsize=(10, 2.0 * rows + 0.8), sharex=True, squeeze=False, layout="constrained")
    axes = axes[:, 0]
    t = log.t - log.t[0]
    pushes = np.abs(log.tau_ext).sum(axis=1) > 0
    kp = np.array([np.diag(k).mean() for k in log.kp])
    switches = t[1:][np.abs(np.diff(kp)) > 0]
    outside = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0, "fontsize": 8}
    for ax, c, lin in zip(axes, cols, prismatic):
        ax.plot(t, log.q[:, c], color="C0", lw=1.4, label="q (link)")
        if feedback != "q":
            shown = _position(log, motors, c) if feedback == "theta" and motors is not None else getattr(log, feedback)[:, c]
            ax.plot(t, shown, color="C1", lw=1.0, ls="--", label=labels[feedback])
        ax.plot(t, log.q_des[:, c], color="k", lw=0.8, ls=":", label="q_d")
        ax.set_ylabel(f"{names[c]} [{'m' if lin else 'rad'}]")
        _floor_span(ax, 1e-4 if lin else 1e-3)
    axes[0].legend(**outside)
    ax = axes[len(cols)]
    for k, c in enumerate(cols):  # one style per joint (colour, then marker); solid: motor torque, dashed: spring torque
        for i in ([c] if motors is None else motors[c]):  # each of the joint's motors, in the joint's colour
            ax.plot(t, log.tau_m[:, i], lw=0.9, **joint_style(k, len(t)))
        ax.plot(t, log.tau[:, c], lw=0.9, ls="--", **joint_style(k, len(t)))
    handles = [Line2D([], [], color="k", lw=0.9, label="τ_m (motor)"), Line2D([], [], color="k", lw=0.9, ls="--", label="τ = ψ(θ − q)")]
    if len(cols) > 1:
        handles += [Line2D([], [], lw=2.0, label=names[c], **{**joint_style(k), "markevery": None}) for k, c in enumerate(cols)]
    ax.legend(handles=handles, ncol=1 if len(handles) <= 8 else 2, **outside)
    ax.set_ylabel("force [N]" if all(prismatic) else "torque [N m]" if not any(prismatic) else "torque [N m] / force [N]")
    _floor_span(ax, 1e-2)
    if stiff:  # σ per sample where stiffness motors or motor pairs move it
        ax = axes[len(cols) + 1]
        sigma = np.asarray(log.sigma)
        for k, c in enumerate(cols):
            if c in stiff:
                ax.plot(t, sigma[:, c], lw=1.0, label=f"σ {names[c]}", **joint_style(k, len(t)))
        ax.set_ylabel("σ [rad]")
        ax.legend(**outside)
        _floor_span(ax, 1e-3)
    if contact is not None:
        _plot_contact(axes[len(cols) + 1 + int(bool(stiff))], t, *contact, outside)
    if energies:
        ax = axes[-1]
        curves = [(label, v - np.nanmin(v)) for name, label in (("V", "V (28)"), ("V1", "V₁ (11)"))
                  if not np.isnan(v := np.asarray(getattr(log, name), dtype=float)).all()]
        if len(curves) == 2 and _coincide(curves[0][1], curves[1][1]):
            ax.plot(t, curves[0][1], lw=1.0, color="C0", label=f"{curves[0][0]} − min = {curves[1][0]} − min (they coincide)")
        else:  # V solid, V₁ dashed over it: where they meet, both show
            for (label, v), style in zip(curves, ({"color": "C0"}, {"color": "C1", "ls": "--"})):
                ax.plot(t, v, lw=1.0, label=f"{label} − min", **style)
        ax.set_ylabel("energy [J]")
        if ax.get_lines():
            ax.legend(**outside)
        _floor_span(ax, 1e-6)
    for ax in axes:
        for s in switches:
            ax.axvline(s, color="grey", lw=0.8, ls="-.")
        if pushes.any():
            ax.fill_between(t, 0, 1, where=pushes, transform=ax.get_xaxis_transform(), color="red", alpha=0.15, lw=0)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(_title(log, title, kp), fontsize=10)
    if path is not None:
        fig.savefig(Path(path), dpi=110)
    return fig


def _joint_motors(log: Any, joints: list[str]) -> list[list[int]] | None:
    """Per joint, the columns of its motors in ``log.theta`` (``meta["motor_names"]``: the joint's own name, then
    ``<joint>_…``); None for a log with one motor per joint (the columns are the joints')."""
    motors = list(log.meta.get("motor_names") or ())
    if not motors or motors == joints:
        return None
    return [[i for i, m in enumerate(motors) if m == j or (m.startswith(j + "_") and m not in joints)] for j in joints]


def _position(log: Any, motors: list[list[int]], c: int) -> Any:
    """Joint c's motor-side position [rad]: its position motor (named as the joint), or its pair's mean."""
    theta = np.asarray(log.theta)
    names = list(log.meta.get("motor_names") or ())
    own = [i for i in motors[c] if names[i] == list(log.joint_names)[c]]
    return theta[:, own[0]] if own else theta[:, motors[c]].mean(axis=1)


def joint_style(k: int, samples: int = 0) -> dict[str, Any]:
    """Line style of the k-th joint (or object) of a plot: colour ``C{k mod 10}``, and from the 11th on
    a marker (``o``, ``s``, ``^``, ...) every tenth of ``samples`` points, so that 80 stay apart."""
    style: dict[str, Any] = {"color": f"C{k % 10}"}
    marker = MARKERS[(k // 10) % len(MARKERS)]
    if marker is not None:
        style.update(marker=marker, ms=4, markevery=max(1, samples // 10) if samples else None)
    return style


def _title(log: Any, title: str | None, kp: np.ndarray) -> str:
    """The figure's title: the controller (its equation where that is not its name in words) and its gains.

    K_P [N m/rad] for the joint-space controllers; for the Cartesian one (whose ``kp`` is the
    posture stiffness K_n) its K_x when the log's controller text names it, and K_n.
    """
    if title:
        return title
    name = str(log.meta.get("controller_name", ""))
    equation = str(log.meta.get("equation", ""))
    words = [w for w in re.split(r"[^a-z]+", equation.lower()) if len(w) > 2]
    head = name if not equation or (words and all(w in name.lower() for w in words)) else f"{name} {equation}"
    gains = ", ".join(f"{k:g}" for k in dict.fromkeys(np.round(kp, 6)))  # each K_P of the run (mean of the diagonal), in order
    if "Cartesian" in name:
        found = re.search(r"K_x diag \[([^\]]*)\]", str(log.meta.get("controller", "")))
        parts = []
        if found:
            k = [float(v) for v in found.group(1).split(",")]
            uniform = len(k) == 6 and len(set(k[:3])) == 1 and len(set(k[3:])) == 1
            translation, rotation = (f"{k[0]:g}", f"{k[3]:g}") if uniform else (f"diag {k[:3]}", f"diag {k[3:]}")
            parts = [f"K_x = {translation} N/m, {rotation} N m/rad"]
        return ", ".join([head, *parts, f"posture K_n = {gains} N m/rad"])
    return f"{head}, K_P = {gains} N m/rad"


def _contact_norms(log: Any) -> tuple[list[str], np.ndarray, np.ndarray] | None:
    """The objects' names, |F| [N] and peak |F| [N] (samples, objects) of a run with contact; None without."""
    force = getattr(log, "contact_force", None)
    if force is None or np.ndim(force) != 3 or np.shape(force)[1] == 0:
        return None
    norm = np.linalg.norm(np.asarray(force, dtype=float), axis=2)
    peak = getattr(log, "contact_peak", None)
    peak = norm if peak is None else np.asarray(peak, dtype=float)
    if not (np.any(norm > 0) or np.any(peak > 0)):
        return None
    names = [str(n) for n in log.meta.get("contact_objects") or ()]
    if len(names) != norm.shape[1]:
        names = [f"object {j}" for j in range(norm.shape[1])]
    return names, norm, peak


def _plot_contact(ax: Any, t: np.ndarray, names: list[str], norm: np.ndarray, peak: np.ndarray, outside: dict[str, Any]) -> None:
    """The contact panel: |F| per touched object, its peak between samples faint where it differs."""
    from matplotlib.lines import Line2D

    handles = []
    faint = False
    for j, name in enumerate(names):
        if not (np.any(norm[:, j] > 0) or np.any(peak[:, j] > 0)):
            continue  # never touched
        style = joint_style(j, len(t))
        if np.any(np.abs(peak[:, j] - norm[:, j]) > 1e-9 * max(1.0, float(np.max(peak[:, j])))):
            ax.plot(t, peak[:, j], color=style["color"], lw=0.8, alpha=0.35, drawstyle="steps-post")  # a sample's peak: its cycles after it
            faint = True
        ax.plot(t, norm[:, j], lw=1.0, **style)
        handles.append(Line2D([], [], lw=1.0, label=name, **{**style, "markevery": None}))
    if faint:
        handles.append(Line2D([], [], color="grey", lw=0.8, alpha=0.35, label="peak between samples"))
    ax.legend(handles=handles, ncol=1 if len(handles) <= 8 else 2, **outside)
    ax.set_ylabel("contact force [N]")
    ax.set_ylim(bottom=0.0)
    _floor_span(ax, 1e-2)


def _coincide(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two curves are one line on the plot: apart by under 0.5 % of their span everywhere."""
    span = max(float(np.nanmax(a)) - float(np.nanmin(a)), float(np.nanmax(b)) - float(np.nanmin(b)), 1e-12)
    gap = np.abs(a - b)
    return bool(np.all(np.isnan(gap) | (gap <= 5e-3 * span)))


def _floor_span(ax: Any, minimum: float) -> None:
    """Keep the y range at least ``minimum`` wide, so that rounding noise on a flat trace is not
    autoscaled into large wiggles."""
    lo, hi = ax.get_ylim()
    if hi - lo < minimum:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * minimum, mid + 0.5 * minimum)


FAILED = ("diverged", "error", "lost", "stopped")
"""What :func:`sweep_map` marks as a failed cell: a row's status or verdict."""
UNSETTLED = ("oscillating", "creeping", "too short to tell")
"""Verdicts of a run that had not settled at its end, without failing: a sweep map circles them."""


def _label(name: str) -> str:
    """An axis label: the column's name and its unit (:data:`UNITS`) where known."""
    unit = UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


def tick_labels(values: Sequence[Any]) -> list[str]:
    """Tick labels of one axis in one format: whole numbers as such, else one fixed-point or one
    scientific format (with a common count of digits) for every tick; other values as text."""
    if not all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in values):
        return [str(v) for v in values]
    numbers = np.asarray(values, dtype=float)
    finite = numbers[np.isfinite(numbers)]
    if finite.size and np.all(finite == np.round(finite)) and np.max(np.abs(finite)) < 1e6:
        return [f"{v:.0f}" if math.isfinite(v) else str(v) for v in numbers]
    nonzero = np.abs(finite[finite != 0])
    if nonzero.size and (nonzero.max() >= 1e4 or nonzero.min() < 1e-3 or nonzero.max() / nonzero.min() >= 1e3):
        for digits in range(0, 6):  # scientific, the fewest mantissa digits that keep the ticks apart and exact to 3 digits
            labels = [f"{v:.{digits}e}" for v in numbers]
            if len(set(labels)) == len(labels) and np.allclose([float(t) for t in labels], numbers, rtol=5e-3, equal_nan=True):
                return labels
        return [f"{v:.5e}" for v in numbers]
    for digits in range(0, 7):  # fixed point, the fewest decimals that keep 3 significant digits of each
        labels = [f"{v:.{digits}f}" for v in numbers]
        if len(set(labels)) == len(labels) and np.allclose([float(t) for t in labels], numbers, rtol=5e-3, equal_nan=True):
            return labels
    return [f"{v:.6f}" for v in numbers]


def sweep_map(
    df: Any, x: str, y: str, value: str = "steady_state_error", path: str | Path | None = None, *,
    ax: Any = None, log: bool | None = None, title: str | None = None,
) -> Any:
    """A heat map of one metric of a sweep's table over two of its parameters, failed cells marked ✕.

    Each cell is one (x, y) pair; where the table holds several rows for it (other parameters
    varied too), the cell shows the worst (largest) value and counts as failed if any row
    failed. A failed cell (status or verdict in :data:`FAILED`) is drawn grey with a cross;
    a cell whose run did not settle (a verdict in :data:`UNSETTLED`) gets a circle.

    Args:
        df: The table of :func:`vsa_pin.sweep` (or :func:`vsa_pin.sweeps.read_table`).
        x: The parameter column along the horizontal axis, e.g. ``"kp"``.
        y: The parameter column along the vertical axis, e.g. ``"perturbation.payload_mass"``.
        value: The metric column to colour.
        path: Write the figure here (PNG, SVG, ...) when given.
        ax: Draw into this matplotlib axes instead of a new figure.
        log: Logarithmic colours (default: when the finite values span more than a decade).
        title: The axes' title (default: ``value``).

    Returns:
        The matplotlib axes.
    """
    plt = _pyplot()
    for name in (x, y, value):
        if name not in df:
            raise VsaPinError(f"sweep_map: the table has no column '{name}'; columns are: {', '.join(map(str, df.columns))}")
    try:
        np.asarray(df[value], dtype=float)
    except (TypeError, ValueError):
        raise VsaPinError(f"sweep_map: the column '{value}' is not numeric; map a metric such as steady_state_error") from None
    bad = np.zeros(len(df), dtype=bool)
    for col in ("status", "verdict"):
        if col in df:
            bad |= df[col].astype(str).isin(FAILED).to_numpy()
    restless = df["verdict"].astype(str).isin(UNSETTLED).to_numpy() if "verdict" in df else np.zeros(len(df), dtype=bool)
    xs, ys = sorted(df[x].unique()), sorted(df[y].unique())
    grid = np.full((len(ys), len(xs)), np.nan)
    failed = np.zeros_like(grid, dtype=bool)
    unsettled = np.zeros_like(grid, dtype=bool)
    values = np.asarray(df[value], dtype=float)
    for k, (xv, yv) in enumerate(zip(df[x], df[y])):
        i, j = ys.index(yv), xs.index(xv)
        failed[i, j] |= bad[k]
        unsettled[i, j] |= restless[k]
        if np.isfinite(values[k]) and not bad[k]:
            grid[i, j] = values[k] if np.isnan(grid[i, j]) else max(grid[i, j], values[k])
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.8))
    from matplotlib.colors import LogNorm, Normalize

    finite = grid[np.isfinite(grid) & (grid > 0)]
    if log is None:
        log = finite.size > 1 and finite.max() / finite.min() > 10
    norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if log and finite.size else Normalize()
    shown = np.ma.masked_invalid(np.where(failed, np.nan, grid))
    mesh = ax.pcolormesh(np.arange(len(xs) + 1), np.arange(len(ys) + 1), shown, norm=norm, cmap="viridis", shading="flat")
    ax.figure.colorbar(mesh, ax=ax, label=_label(value))
    for i, j in zip(*np.nonzero(failed)):
        ax.add_patch(plt.Rectangle((j, i), 1, 1, color="0.75", zorder=2))
        ax.plot([j + 0.15, j + 0.85], [i + 0.15, i + 0.85], color="k", lw=1, zorder=3)
        ax.plot([j + 0.15, j + 0.85], [i + 0.85, i + 0.15], color="k", lw=1, zorder=3)
    for i, j in zip(*np.nonzero(unsettled & ~failed)):
        ax.plot(j + 0.5, i + 0.5, "o", mfc="none", mec="w", ms=9, zorder=3)
    ax.set_xticks(np.arange(len(xs)) + 0.5, tick_labels(xs), rotation=45)
    ax.set_yticks(np.arange(len(ys)) + 0.5, tick_labels(ys))
    ax.set_xlabel(_label(x))
    ax.set_ylabel(_label(y))
    ax.set_title(title or f"{value} (✕: failed, ○: not settled)", fontsize=10)
    if path is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(path, dpi=110)
    return ax


# ---------------------------------------------------------------------- summaries (notebooks)
class Summary:
    """A short table (name → value) that a notebook shows as HTML and a terminal as text."""

    def __init__(self, title: str, rows: Sequence[tuple[str, str]]) -> None:
        self.title = title
        self.rows = list(rows)

    def _repr_html_(self) -> str:
        import html

        cells = "".join(
            f'<tr><th style="text-align: left">{html.escape(k)}</th><td style="text-align: left">{html.escape(v)}</td></tr>'
            for k, v in self.rows
        )
        return f"<table><caption style=\"text-align: left\"><b>{html.escape(self.title)}</b></caption>{cells}</table>"

    def __repr__(self) -> str:
        width = max((len(k) for k, _ in self.rows), default=0)
        return "\n".join([self.title, *(f"  {k:<{width}}  {v}" for k, v in self.rows)])


def _number(value: Any, unit: str = "") -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    return (f"{v:.4g} {unit}" if unit else f"{v:.4g}").strip()


def log_summary(log: Any) -> Summary:
    """A run in a few lines: the controller, the time simulated, the joints, the backend, the
    metrics of :func:`vsa_pin.metrics.summary` (the verdict first) and the objects touched."""
    from ..studies.metrics import summary

    meta = log.meta
    name = str(meta.get("controller_name", "?"))
    equation = str(meta.get("equation", ""))
    t = np.asarray(log.t, dtype=float)
    rows = [
        ("controller", f"{name} {equation}".strip()),
        ("simulated", f"{float(t[-1] - t[0]):.4g} s, {len(t)} samples" if len(t) else "nothing"),
        ("joints", ", ".join(log.joint_names) or str(np.shape(log.q)[1])),
        ("backend", str(meta.get("backend", "?"))),
    ]
    if meta.get("stopped"):
        rows.append(("stopped", str(meta["stopped"])))
    try:
        metrics = summary(log)
    except Exception as e:  # noqa: BLE001 - a summary of a broken log says so instead of failing
        rows.append(("metrics", f"not available ({e})"))
        metrics = {}
    if metrics:
        rows.append(("verdict", str(metrics.get("verdict"))))
        for key in ("steady_state_error", "rms_error", "overshoot", "settling_time", "peak_deflection_ratio"):
            rows.append((key, _number(metrics.get(key), UNITS.get(key, "").replace("–", ""))))
    peak = np.asarray(getattr(log, "contact_peak", None) if getattr(log, "contact_peak", None) is not None else np.zeros((0, 0)), dtype=float)
    names = [str(n) for n in meta.get("contact_objects") or ()]
    touched = [n for j, n in enumerate(names) if peak.ndim == 2 and j < peak.shape[1] and bool(np.any(peak[:, j] > 0))]
    if touched:
        rows.append(("touched", ", ".join(str(n) for n in touched)))
    return Summary(f"SimLog: {name}", rows)


def sweep_summary(df: Any) -> Summary:
    """A sweep's table in a few lines: rows, statuses and verdicts counted, each parameter's values
    (the columns before ``seed``) and the range of each metric."""
    columns = list(map(str, df.columns))
    params = columns[: columns.index("seed")] if "seed" in columns else []
    rows = [("rows", str(len(df)))]
    for col in ("status", "verdict"):
        if col in df:
            counts = df[col].astype(str).value_counts()
            rows.append((col, ", ".join(f"{k}: {v}" for k, v in counts.items())))
    for col in params:
        values = list(dict.fromkeys(df[col].astype(str)))
        shown = ", ".join(values[:8]) + (f", … ({len(values)} values)" if len(values) > 8 else "")
        unit = UNITS.get(col)
        rows.append((f"{col} [{unit}]" if unit else col, shown))
    for col in ("steady_state_error", "rms_error", "settling_time", "peak_deflection_ratio", "wall_time"):
        if col in df:
            v = np.asarray(df[col], dtype=float)
            v = v[np.isfinite(v)]
            if v.size:
                unit = UNITS.get(col, "").replace("–", "")
                rows.append((col, f"{_number(v.min())} … {_number(v.max(), unit)} (median {_number(np.median(v), unit)})"))
    return Summary("sweep", rows)
