"""What every message shares: field types, bounds, the senders only one process may be, and
the checks each message's ``check()`` is built from (each raises ``ValueError``)."""

from __future__ import annotations

import numpy as np

from common.keys import valid_name

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rpm4 = tuple[float, float, float, float]

MAX_RPM = 1.0e5
MAX_FRAME = 2**53
MAX_SIM_TIME = 1.0e7  # s; ten times the longest mission allowed (sim.max_sim_time_s)
WORLD = "world"  # the sender of what the world publishes
COORDINATOR = "coordinator"  # the sender of what the coordinator publishes


def check_name(value: str, field: str) -> None:
    if not valid_name(value):
        raise ValueError(f"{field} {value!r} is not a valid id")


def check_frame(frame: int) -> None:
    if not 0 <= frame < MAX_FRAME:
        raise ValueError(f"frame {frame} out of range")


def check_time(sim_time: float) -> None:
    if not 0.0 <= sim_time <= MAX_SIM_TIME:
        raise ValueError(f"sim_time {sim_time} outside [0, {MAX_SIM_TIME:g}]")


def check_sender(sender: str, expected: str) -> None:
    if sender != expected:
        raise ValueError(f"sender {sender!r}: only the {expected} publishes this")


def array_of(data: bytes, dtype: str, field: str, width: int = 1) -> np.ndarray:
    """``data`` as a read-only numpy array of ``dtype`` (little-endian), ``width`` per row."""
    item = np.dtype(dtype).itemsize * width
    if len(data) % item:
        raise ValueError(f"{field}: {len(data)} bytes is not a whole number of items")
    out = np.frombuffer(data, dtype=dtype)
    return out.reshape(-1, width) if width > 1 else out


def check_finite(values: np.ndarray, field: str) -> None:
    if values.size and not np.isfinite(values).all():
        raise ValueError(f"{field}: contains a non-finite number")
