"""One run in time: events, sensors, the recorder, the loop (:func:`simulate`) and its
:class:`SimLog`."""

from .events import (
    Event,
    GainChange,
    Impulse,
    SigmaChange,
    TargetChange,
    apply_event,
    check_events,
    external_torque,
    sort_events,
)
from .log import (
    CONTACT_ARRAYS,
    ENERGY_ARRAYS,
    LOG_ARRAYS,
    LOG_FORMAT,
    MEASURED_ARRAYS,
    PEAK_ARRAYS,
    PIECEWISE_ARRAYS,
    Piecewise,
    SimLog,
    TARGET_ARRAYS,
    expand_log,
    log_energies,
    sigma_groups,
)
from .loop import DEFAULT_LOG_RATE, simulate
from .recorder import CHUNK, Recorder, log_rows
from .sensors import MIN_RESOLUTION, SIGNALS, SensorModel, Sensors

__all__ = [
    "CHUNK",
    "CONTACT_ARRAYS",
    "DEFAULT_LOG_RATE",
    "ENERGY_ARRAYS",
    "Event",
    "GainChange",
    "Impulse",
    "LOG_ARRAYS",
    "LOG_FORMAT",
    "MEASURED_ARRAYS",
    "MIN_RESOLUTION",
    "PEAK_ARRAYS",
    "PIECEWISE_ARRAYS",
    "Piecewise",
    "Recorder",
    "SIGNALS",
    "SensorModel",
    "Sensors",
    "SigmaChange",
    "SimLog",
    "TARGET_ARRAYS",
    "TargetChange",
    "apply_event",
    "check_events",
    "expand_log",
    "external_torque",
    "log_energies",
    "log_rows",
    "sigma_groups",
    "simulate",
    "sort_events",
]
