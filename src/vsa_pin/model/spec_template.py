"""A commented starting spec for any URDF (``vsa-pin init``), read with yourdfpy."""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

from ..exceptions import UrdfError
from .urdf import ERD_PREFIX, check_urdf, resolve_urdf

__all__ = ["spec_text"]

DEFAULT_DEFLECTION = 0.1  # [rad] at which a default spring carries the joint's rated effort


def _read(urdf_file: Path, source: str) -> Any:
    """The URDF as yourdfpy reads it, after :func:`~vsa_pin.urdf.check_urdf` (yourdfpy recovers from
    broken XML and names a missing attribute only by its key)."""
    try:
        import yourdfpy
    except ImportError:
        raise UrdfError(source, "reading a URDF for init needs yourdfpy: pip install yourdfpy") from None
    check_urdf(urdf_file, source)
    try:
        return yourdfpy.URDF.load(str(urdf_file), load_meshes=False, build_scene_graph=False)
    except Exception as e:  # yourdfpy raises many kinds for a broken file
        raise UrdfError(source, f"yourdfpy cannot read it: {type(e).__name__}: {e}") from None


def _degenerate(kind: str, limit: object, effort: float) -> list[str]:
    """What is degenerate in a joint's URDF limits: a range of zero width, an effort of 0."""
    out = []
    lower, upper = getattr(limit, "lower", None), getattr(limit, "upper", None)
    if kind != "continuous" and lower is not None and upper is not None and upper <= lower:
        out.append(f"range [{lower:g}, {upper:g}] has no width")
    if effort <= 0:
        out.append("effort limit is 0 (the spring stiffness defaults to 100)")
    return out


def spec_text(urdf: str, spring: str = "linear", stiffness: float | None = None, output: str | os.PathLike | None = None) -> str:
    """YAML text of a starting spec: every movable joint with a spring sized from its effort limit.

    Args:
        urdf: A URDF path or ``example-robot-data:NAME``.
        spring: ``"linear"`` or ``"progressive"``.
        stiffness: One stiffness [N m/rad] for every joint; default effort / 0.1 rad per joint.
        output: Where the spec will be written (the URDF path is made relative to it);
            default: standard output, whose file is not known: the URDF path is then
            absolute, so the spec works wherever it is saved.

    A joint whose URDF limits are degenerate (lower = upper, or effort 0) gets a
    ``# WARNING`` comment, and a :class:`UserWarning` says so.
    """
    desc = resolve_urdf(urdf, Path.cwd())
    model = _read(desc.urdf_path, urdf)
    if urdf.startswith(ERD_PREFIX):
        urdf_ref = urdf
    else:
        if output is not None:
            urdf_ref = os.path.relpath(desc.urdf_path, Path(output).resolve().parent)
        else:
            urdf_ref = str(Path(desc.urdf_path).resolve())
    lines = [
        f"# VSA spec for {model.robot.name}, written by `vsa-pin init` from {urdf}.",
        "# Units: rad, N m, N m/rad, kg m^2 (prismatic joints: m, N, N/m, kg). Reference: docs/spec.md.",
        "# Next: set real values, then run `vsa-pin check THIS_FILE` (can the springs hold the arm?).",
        *(["# The URDF path is absolute: this spec was printed, not written to a known file."] if output is None and not urdf.startswith(ERD_PREFIX) else []),
        f"urdf: {urdf_ref}",
        f"name: {model.robot.name}-vsa",
    ]
    movable: list[tuple[str, Any]] = []
    locked: list[tuple[str, Any]] = []
    for name, joint in model.joint_map.items():
        if joint.type in ("fixed",):
            continue
        if joint.type in ("floating", "planar"):
            lines.append(f"# joint {name} ({joint.type}) is not supported: vsa_pin models fixed-base arms")
            continue
        (locked if joint.mimic is not None else movable).append((name, joint))
    if not movable:
        raise UrdfError(urdf, "the URDF has no movable joint (revolute, continuous or prismatic) that is not a mimic joint: "
                              "nothing to make elastic")
    if locked:
        lines.append("locked_joints:  # mimic joints (grippers) are frozen; remove to make them elastic")
        for name, joint in locked:
            lo = joint.limit.lower if joint.limit is not None and joint.limit.lower is not None else 0.0
            lines.append(f"  {name}: {max(0.0, lo):g}")
    lines += [
        "defaults:",
        "  motor_inertia: 0.1      # B [kg m^2]: rotor inertia x gear ratio^2, reflected to the joint",
        "  link_damping: 0.1       # D_q [N m s/rad]",
        "  motor_damping: 0.05     # D_theta [N m s/rad]",
        "  max_deflection: 0.2     # spring range |theta - q| [rad]",
        "joints:",
    ]
    rotary = next((name for name, joint in movable if joint.type != "prismatic"), None)  # where the commented blocks go
    for name, joint in movable:
        lim = joint.limit
        effort = float(lim.effort) if lim is not None and lim.effort else 0.0
        k = stiffness if stiffness is not None else (effort / DEFAULT_DEFLECTION if effort > 0 else 100.0)
        unit = "N/m" if joint.type == "prismatic" else "N m/rad"
        rng = "continuous" if joint.type == "continuous" or lim is None or lim.lower is None else f"[{lim.lower:g}, {lim.upper:g}]"
        lines.append(f"  {name}:  # {joint.type}, range {rng}, effort {effort:g}")
        problems = _degenerate(joint.type, lim, effort)
        if problems:
            text = f"joint '{name}': the URDF's {' and '.join(problems)}; set real values"
            lines.append(f"    # WARNING: {text}")
            warnings.warn(text, UserWarning, stacklevel=2)
        if spring == "progressive":
            lines.append(
                f"    spring: {{type: progressive, stiffness_min: {0.25 * k:.6g}, stiffness_max: {k:.6g}, deflection_scale: 0.05}}  # [{unit}]"
            )
        else:
            lines.append(f"    spring: {{type: linear, stiffness: {k:.6g}}}  # [{unit}]")
        if name == rotary:
            lines += MOVED_STIFFNESS
    return "\n".join(lines) + "\n"


MOVED_STIFFNESS = [
    "    # Stiffness that a motor moves (docs/via.md), on this or any joint: delete the spring line above,",
    "    # uncomment the spring and sigma lines and ONE of the two blocks (under defaults: for every joint).",
    "    # spring: {type: antagonistic, torque_scale: 2.0, rate: 10.0}  # [N m], [1/rad]; a pair also takes tension",
    "    # sigma: 0.1                 # the initial stiffness coordinate s [rad]",
    "    # stiffness_motor:           # FSJ/VSA-II-like: a second motor <joint>_sigma whose position is sigma",
    "    #   motor_inertia: 0.01      # B_sigma [kg m^2] (required)",
    "    #   motor_damping: 0.05      # D_sigma [N m s/rad]",
    "    #   max_motor_torque: 40.0   # [N m]",
    "    #   max_motor_speed: 30.0    # [rad/s] where the drive's torque-speed line reaches 0 (optional)",
    "    #   range: [0.0, 0.3]        # sigma [rad] (required)",
    "    # pair:                      # qbmove-like: motors <joint>_a and <joint>_b, each pulling through one such spring",
    "    #   motor_inertia: 0.05      # B [kg m^2] of each motor (or [a, b]); default half the joint's",
    "    #   max_motor_torque: 40.0   # [N m] each",
    "    #   range: [-3.5, 3.5]       # [rad] each motor (or [[lo_a, hi_a], [lo_b, hi_b]]); s = (theta_a - theta_b)/2",
]
"""The commented ``stiffness_motor:`` and ``pair:`` entries ``vsa-pin init`` writes under the first revolute joint."""
