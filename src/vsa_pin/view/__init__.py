"""What a person looks at: plots of a log, light meshes, the browser view (meshcat)."""

from .meshes import MAX_FACES, MAX_FILE_BYTES, ghost_geometry, light_geometry
from .plotting import (
    FAILED,
    MARKERS,
    Summary,
    UNITS,
    UNSETTLED,
    joint_style,
    log_summary,
    plot_formats,
    plot_log,
    sweep_map,
    sweep_summary,
    tick_labels,
)
from .viewer import COINCIDE, GHOSTS, ReplayFile, Viewer, ViewerUnavailable, inline_html

__all__ = [
    "COINCIDE",
    "FAILED",
    "GHOSTS",
    "MARKERS",
    "MAX_FACES",
    "MAX_FILE_BYTES",
    "ReplayFile",
    "Summary",
    "UNITS",
    "UNSETTLED",
    "Viewer",
    "ViewerUnavailable",
    "ghost_geometry",
    "inline_html",
    "joint_style",
    "light_geometry",
    "log_summary",
    "plot_formats",
    "plot_log",
    "sweep_map",
    "sweep_summary",
    "tick_labels",
]
