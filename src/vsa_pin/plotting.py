"""Matplotlib figures of a :class:`~vsa_pin.SimLog` (optional: ``pip install matplotlib``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import VsaPinError

__all__ = ["FAILED", "plot_formats", "plot_log", "sweep_map"]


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
    rows = len(cols) + 1 + int(contact is not None) + int(energies)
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
            ax.plot(t, getattr(log, feedback)[:, c], color="C1", lw=1.0, ls="--", label=labels[feedback])
        ax.plot(t, log.q_des[:, c], color="k", lw=0.8, ls=":", label="q_d")
        ax.set_ylabel(f"{names[c]} [{'m' if lin else 'rad'}]")
        _floor_span(ax, 1e-4 if lin else 1e-3)
    axes[0].legend(**outside)
    ax = axes[len(cols)]
    for k, c in enumerate(cols):  # one colour per joint; solid: motor torque, dashed: spring torque
        ax.plot(t, log.tau_m[:, c], color=f"C{k % 10}", lw=0.9)
        ax.plot(t, log.tau[:, c], color=f"C{k % 10}", lw=0.9, ls="--")
    handles = [Line2D([], [], color="k", lw=0.9, label="τ_m (motor)"), Line2D([], [], color="k", lw=0.9, ls="--", label="τ = ψ(θ − q)")]
    if len(cols) > 1:
        handles += [Line2D([], [], color=f"C{k % 10}", lw=2.0, label=names[c]) for k, c in enumerate(cols)]
    ax.legend(handles=handles, ncol=1 if len(handles) <= 8 else 2, **outside)
    ax.set_ylabel("force [N]" if all(prismatic) else "torque [N m]" if not any(prismatic) else "torque [N m] / force [N]")
    _floor_span(ax, 1e-2)
    if contact is not None:
        _plot_contact(axes[len(cols) + 1], t, *contact, outside)
    if energies:
        ax = axes[-1]
        for name, label in (("V", "V (28)"), ("V1", "V₁ (11)")):
            v = getattr(log, name)
            if not np.isnan(v).all():
                ax.plot(t, v - np.nanmin(v), lw=1.0, label=f"{label} − min")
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
    kp_text = ", ".join(f"{k:g}" for k in dict.fromkeys(np.round(kp, 6)))
    name = log.meta.get("controller_name", "")
    fig.suptitle(title or f"{name} {log.meta.get('equation', '')}, K_P = {kp_text} N m/rad", fontsize=10)
    if path is not None:
        fig.savefig(Path(path), dpi=110)
    return fig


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
        colour = f"C{j % 10}"
        if np.any(np.abs(peak[:, j] - norm[:, j]) > 1e-9 * max(1.0, float(np.max(peak[:, j])))):
            ax.plot(t, peak[:, j], color=colour, lw=0.8, alpha=0.35, drawstyle="steps-post")  # a sample's peak: its cycles after it
            faint = True
        ax.plot(t, norm[:, j], color=colour, lw=1.0)
        handles.append(Line2D([], [], color=colour, lw=1.0, label=name))
    if faint:
        handles.append(Line2D([], [], color="grey", lw=0.8, alpha=0.35, label="peak between samples"))
    ax.legend(handles=handles, ncol=1 if len(handles) <= 8 else 2, **outside)
    ax.set_ylabel("contact force [N]")
    ax.set_ylim(bottom=0.0)
    _floor_span(ax, 1e-2)


def _floor_span(ax: Any, minimum: float) -> None:
    """Keep the y range at least ``minimum`` wide, so that rounding noise on a flat trace is not
    autoscaled into large wiggles."""
    lo, hi = ax.get_ylim()
    if hi - lo < minimum:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * minimum, mid + 0.5 * minimum)


FAILED = ("diverged", "error", "lost", "stopped")
"""What :func:`sweep_map` marks as a failed cell: a row's status or verdict."""


def sweep_map(
    df: Any, x: str, y: str, value: str = "steady_state_error", path: str | Path | None = None, *,
    ax: Any = None, log: bool | None = None, title: str | None = None,
) -> Any:
    """A heat map of one metric of a sweep's table over two of its parameters, failed cells marked ✕.

    Each cell is one (x, y) pair; where the table holds several rows for it (other parameters
    varied too), the cell shows the worst (largest) value and counts as failed if any row
    failed. A failed cell (status or verdict in :data:`FAILED`) is drawn grey with a cross;
    a cell whose run did not settle (verdict ``"oscillating"``) gets a circle.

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
    restless = df["verdict"].astype(str).eq("oscillating").to_numpy() if "verdict" in df else np.zeros(len(df), dtype=bool)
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
    ax.figure.colorbar(mesh, ax=ax, label=value)
    for i, j in zip(*np.nonzero(failed)):
        ax.add_patch(plt.Rectangle((j, i), 1, 1, color="0.75", zorder=2))
        ax.plot([j + 0.15, j + 0.85], [i + 0.15, i + 0.85], color="k", lw=1, zorder=3)
        ax.plot([j + 0.15, j + 0.85], [i + 0.85, i + 0.15], color="k", lw=1, zorder=3)
    for i, j in zip(*np.nonzero(unsettled & ~failed)):
        ax.plot(j + 0.5, i + 0.5, "o", mfc="none", mec="w", ms=9, zorder=3)
    ax.set_xticks(np.arange(len(xs)) + 0.5, [f"{v:.3g}" if isinstance(v, (int, float, np.number)) else str(v) for v in xs], rotation=45)
    ax.set_yticks(np.arange(len(ys)) + 0.5, [f"{v:.3g}" if isinstance(v, (int, float, np.number)) else str(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title or f"{value} (✕: failed, ○: not settled)", fontsize=10)
    if path is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(path, dpi=110)
    return ax
