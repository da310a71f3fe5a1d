"""The version of vsa_pin (one place: the package, saved logs and the docs read it here)."""

__version__ = "0.1.0"
