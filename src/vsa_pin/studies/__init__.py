"""Judging runs and running many: metrics of a log, picklable scenarios, journaled sweeps."""

from .metrics import BAND, BAND_FLOOR, TOLERANCE, VERDICTS, objects_touched, summary
from .scenario import (
    DICT_FIELDS,
    PERTURBATION_KEYS,
    PLANT_KEYS,
    SENSOR_KEYS,
    Scenario,
    cached_robot,
    spec_digest,
)
from .sweeps import (
    FINGERPRINT_VERSION,
    JOURNAL_SUFFIX,
    MAX_RUNS,
    STATUSES,
    grid,
    journal_path,
    read_table,
    sweep,
)

__all__ = [
    "BAND",
    "BAND_FLOOR",
    "DICT_FIELDS",
    "FINGERPRINT_VERSION",
    "JOURNAL_SUFFIX",
    "MAX_RUNS",
    "PERTURBATION_KEYS",
    "PLANT_KEYS",
    "SENSOR_KEYS",
    "STATUSES",
    "Scenario",
    "TOLERANCE",
    "VERDICTS",
    "cached_robot",
    "grid",
    "journal_path",
    "objects_touched",
    "read_table",
    "spec_digest",
    "summary",
    "sweep",
]
