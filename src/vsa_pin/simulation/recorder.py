"""What a run keeps while it runs: every cycle in a short buffer, thinned into the log as the buffer fills.

``simulate`` writes each control cycle's row (state, command, applied torque, q̄, target, and
what the sensors read) into buffers of :data:`CHUNK` cycles. When they fill, the
:class:`Recorder` moves every ``stride``-th row into the log, keeps for each log sample the
largest spring deflection |θ − q| of the cycles it stands for (``deflection_peak``) and, with
an environment, the largest contact force per object (``contact_peak``), counts
the cycles with a saturated drive, and keeps the last few rows (what a delayed sensor reads
back). Memory is the log's plus a fixed buffer, whatever the run's length.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..dynamics.plant import drive_bounds

__all__ = ["CHUNK", "Recorder", "log_rows"]

FloatArray = NDArray[np.float64]

CHUNK = 4096
"""Cycles the buffers hold between two moves into the log."""


def log_rows(samples: int, stride: int) -> NDArray[np.intp]:
    """The cycles a log of ``samples`` cycles keeps: every ``stride``-th, and the last."""
    keep = np.arange(0, samples, stride)
    if samples and keep[-1] != samples - 1:
        keep = np.append(keep, samples - 1)
    return keep


class Recorder:
    """A run's rows (module doc). Buffer row r holds cycle ``base + r``.

    Args:
        samples: Cycles the run will log at most (its control cycles + 1).
        n: Joints.
        stride: The log keeps every ``stride``-th cycle, and the last.
        own_tau_m: Whether the applied torque differs from u (a torque loop, drive limits).
        history: Rows to keep behind the newest when the buffers move (≥ 1; delay + 1 for sensors).
        limit: The drives' torque limits [N m] (counted as saturated at them), or None.
        contact: ``(objects, rows)``: the environment's object count and a function of state rows giving
            per object the contact force, point and depth, and the contact energy
            (:meth:`~vsa_pin.backends.Backend.contact_rows`); None without an environment. The backend's loop
            may fill a cycle's contact itself (:attr:`contact_rows`, from the plant's own evaluation at the
            cycle's start); the recorder evaluates the function only for the cycles it left unfilled.
        m: Motors (default n): the state rows are x = (q, q̇, θ, θ̇), 2n + 2m wide, and u, τ_m m wide.
        positions: With m > n, the (n, m) map from θ to the joints' position coordinates, for the deflection
            peaks |p(θ) − q|.
        speed: The drives' speed limits v_max [rad/s] where some is finite (a cycle counts as saturated where the
            applied torque is at a bound of the torque–speed line at the cycle's θ̇), or None.
    """

    def __init__(
        self, samples: int, n: int, stride: int, own_tau_m: bool, history: int, limit: FloatArray | None,
        contact: tuple[int, Any] | None = None, m: int | None = None, positions: FloatArray | None = None,
        speed: FloatArray | None = None,
    ) -> None:
        m = n if m is None else m
        self.n, self.m, self.stride, self.history, self.limit = n, m, stride, max(1, history), limit
        self.speed = speed
        self.positions = positions if m != n else None
        self.capacity = min(samples, CHUNK) + self.history + 1
        cap = self.capacity
        self.x = np.empty((cap, 2 * n + 2 * m))
        self.u = np.empty((cap, m))
        self.tau_m = np.empty((cap, m)) if own_tau_m else self.u
        self.qbar = np.full((cap, n), np.nan)
        self.q_des = np.empty((cap, n))
        self.base = 0  # the cycle of buffer row 0
        self.flushed = 0  # cycles below this are in the log
        self.reading: Any = None  # the run's SensorModel (its buffers move with these)
        out = len(log_rows(samples, stride))
        self.out: dict[str, Any] = {
            "x": np.empty((out, 2 * n + 2 * m)), "u": np.empty((out, m)), "tau_m": np.empty((out, m)) if own_tau_m else None,
            "qbar": np.empty((out, n)), "q_des": np.empty((out, n)),
        }
        self.peak = np.zeros((out, n))
        self._contact_rows: Any
        self.objects, self._contact_rows = (0, None) if contact is None else contact
        k = self.objects
        self.contact_rows: tuple[Any, ...] | None = None  # per buffer row: force, point, depth, energy, and whether filled
        if self._contact_rows is not None:
            self.contact_rows = (np.zeros((cap, k, 3)), np.full((cap, k, 3), np.nan), np.zeros((cap, k)), np.zeros(cap),
                                 np.zeros(cap, dtype=bool))
        self.contact: dict[str, FloatArray] = {
            "contact_force": np.zeros((out, k, 3)), "contact_point": np.full((out, k, 3), np.nan),
            "contact_depth": np.zeros((out, k)), "contact_peak": np.zeros((out, k)), "contact_energy": np.zeros(out),
        }
        self.measured: FloatArray | None = None
        self.saturated = 0  # cycles with a drive at its limit (the last cycle's torque is never applied: not counted)

    def _buffers(self) -> list[FloatArray]:
        bufs = [self.x, self.u, self.qbar, self.q_des]
        if self.tau_m is not self.u:
            bufs.append(self.tau_m)
        if self.reading is not None:
            bufs += [self.reading.tau, self.reading.rows]
        if self.contact_rows is not None:
            bufs += list(self.contact_rows)
        return bufs

    def _take(self, lo: int, hi: int, last: bool = False) -> None:
        """Move cycles lo … hi − 1 into the log (``last``: hi − 1 is the run's final sample)."""
        if hi <= lo:
            return
        if self.reading is not None and self.measured is None:
            self.measured = np.empty((len(self.peak), *self.reading.rows.shape[1:]))
        n, stride = self.n, self.stride
        r0, r1 = lo - self.base, hi - self.base
        cycles = np.arange(lo, hi)
        index = cycles // stride
        if last and (hi - 1) % stride:
            index[-1] += 1  # the final sample off the stride: a sample of its own
        x = self.x[r0:r1]
        # the samples' first cycles: index never decreases, so each sample's peak is one reduceat
        starts = np.flatnonzero(np.diff(index, prepend=-1))
        at: Any = index[starts]
        if self.positions is None:
            deflection = np.abs(x[:, 2 * n : 3 * n] - x[:, :n])
        else:  # m motors: the deflection of each joint's position coordinate
            deflection = np.abs(x[:, 2 * n : 2 * n + self.m] @ self.positions.T - x[:, :n])
        if len(starts) == len(index):  # a sample per cycle (a log of every cycle): slices, no reduction
            at = slice(int(index[0]), int(index[-1]) + 1)
            self.peak[at] = np.maximum(self.peak[at], deflection)
        else:
            self.peak[at] = np.maximum(self.peak[at], np.maximum.reduceat(deflection, starts))
        keep = (cycles % stride == 0) | (last & (cycles == hi - 1))
        if self.contact_rows is not None:  # every cycle's contact, for the peaks between kept samples
            rows_of = self.contact_rows
            todo = np.flatnonzero(~rows_of[4][r0:r1])  # the cycles the loop did not fill
            if len(todo):
                for buf, value in zip(rows_of, self._contact_rows(x[todo])):
                    buf[r0 + todo] = value
            force, point, depth, energy = (buf[r0:r1] for buf in rows_of[:4])
            peak = self.contact["contact_peak"]
            peak[at] = np.maximum(peak[at], np.maximum.reduceat(np.linalg.norm(force, axis=2), starts))
            at = index[keep]
            for name, value in (("contact_force", force), ("contact_point", point), ("contact_depth", depth), ("contact_energy", energy)):
                self.contact[name][at] = value[keep]
        if self.limit is not None:
            applied = self.tau_m[r0 : r1 - 1] if last else self.tau_m[r0:r1]
            if self.speed is None:
                self.saturated += int(np.sum(np.any(np.abs(applied) >= self.limit * (1 - 1e-12), axis=1)))
            else:  # at a bound of the torque–speed line at the cycle's motor speed
                lower, upper = drive_bounds(x[: len(applied), 2 * n + self.m :], self.limit, self.speed)
                slack = np.where(np.isfinite(self.limit), 1e-12 * self.limit, 0.0)  # no inf − inf where a drive has no limit
                bound = (applied >= upper - slack) | (applied <= lower + slack)
                self.saturated += int(np.sum(np.any(bound, axis=1)))
        if keep.all() and len(starts) == len(index):  # every cycle kept, one sample each: contiguous rows
            rows: Any = slice(r0, r1)
            at = slice(int(index[0]), int(index[-1]) + 1)
        else:
            rows, at = np.flatnonzero(keep) + r0, index[keep]
        for name, buf in (("x", self.x), ("u", self.u), ("tau_m", self.tau_m), ("qbar", self.qbar), ("q_des", self.q_des)):
            target = self.out[name]
            if target is not None:
                target[at] = buf[rows]
        if self.measured is not None:
            self.measured[at] = self.reading.rows[rows]

    def make_room(self, i: int) -> None:
        """Before cycle i: if fewer than two rows are free, move what is done into the log and keep the last rows."""
        if self.capacity - (i - self.base) >= 2:
            return
        self._take(self.flushed, i - 1)  # the newest row stays unmoved: it may be the run's last
        self.flushed = max(self.flushed, i - 1)
        start = i - self.history
        shift = start - self.base
        for buf in self._buffers():
            buf[: i - start] = buf[shift : i - self.base]
        self.base = start
        self.qbar[i - start :] = np.nan  # rows to be written: q̄ is only logged where it is known
        if self.contact_rows is not None:
            self.contact_rows[4][i - start :] = False
        if self.reading is not None:
            self.reading.base = start

    def contact_log(self, samples: int) -> dict[str, FloatArray]:
        """The kept samples' contact arrays (after :meth:`finish`): force, point, depth, peak, energy."""
        m = len(log_rows(samples, self.stride))
        return {name: value[:m] for name, value in self.contact.items()}

    def finish(self, samples: int) -> tuple[NDArray[np.intp], tuple[Any, ...]]:
        """The kept cycles and the log's (x, u, τ_m, q̄, q_d, deflection_peak, measured rows) for a run of ``samples`` cycles."""
        self._take(self.flushed, samples, last=True)
        kept = log_rows(samples, self.stride)
        m = len(kept)
        u = self.out["u"][:m]
        tau_m = self.out["tau_m"][:m] if self.out["tau_m"] is not None else u
        measured = None if self.measured is None else self.measured[:m]
        return kept, (self.out["x"][:m], u, tau_m, self.out["qbar"][:m], self.out["q_des"][:m], self.peak[:m], measured)
