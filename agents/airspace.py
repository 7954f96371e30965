"""The separation rule as one drone applies it (issue 17), pure: when it may start a change of
altitude, and when a cruise must stop short of another drone's.

Cruising drones keep apart by their altitudes, each ``MissionConfig.altitude_step_m`` (more
than ``RADIUS_Z_M``) from the next. A change of altitude (take-off, a climb, a delivery descent,
landing) is flown in a vertical column the drone claims first (a ``Claim`` in its rotor
commands; the world relays every claim in its ``Traffic``, every ``TICK_FRAMES`` frames). The
drone starts it only at a traffic frame that shows its own request, no conflicting column in
use or asked for earlier (by request frame, then drone id), and no other airborne drone that
could reach the column before stopping; cruising drones stop short of a column in use. All of it
is decided on the world's traffic of a frame, so every agent decides the same in every run. Of
two conflicting requests, one whose column passes the other drone waits for the other.
Positions [m] and velocities [m/s] are in the world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.messages import CRUISE_WAIT, Claim, Traffic
from common.separation import AIRBORNE_M, RADIUS_XY_M, RADIUS_Z_M

CLEAR_XY_M = RADIUS_XY_M + 0.05  # a drone this far from a column's axis is clear of it
BAND_Z_M = RADIUS_Z_M + 0.05  # a column reaches this far above and below its altitudes
BRAKE_MPS2 = 1.0  # the deceleration any drone told to stop is counted on (half the least)
REACH_MARGIN_M = 0.3  # a cruise looks this much further ahead than it needs to stop
NOT_HEARD = "its request for the column is not heard yet"


@dataclass(frozen=True)
class AirspaceRule:
    """How far behind the traffic is: ``lag_s`` [s] from a frame's traffic to the frame at
    which every agent acted on a claim it showed (two traffic periods)."""

    lag_s: float
    brake_mps2: float = BRAKE_MPS2

    def reach(self, speed: float) -> float:
        """How far [m] a drone at ``speed`` [m/s] may travel before it stops when told."""
        return speed * self.lag_s + speed**2 / (2 * self.brake_mps2)


def column(x: float, y: float, z_a: float, z_b: float, since: int) -> Claim:
    """A requested column over (x, y) between altitudes ``z_a`` and ``z_b`` [m]."""
    return (float(x), float(y), float(min(z_a, z_b)), float(max(z_a, z_b)), 0.0, since, False)


def activated(claim: Claim) -> Claim:
    return (*claim[:6], True)  # type: ignore[return-value]


def same_column(a: Claim, b: Claim) -> bool:
    """The same request (axis, altitudes, spread and request frame)."""
    return a[:6] == b[:6]


def axis_distance(claim: Claim, x: float, y: float) -> float:
    return math.hypot(x - claim[0], y - claim[1])


def spans_altitude(claim: Claim, z: float) -> bool:
    """A drone at altitude ``z`` [m] is within the column's vertical reach."""
    return claim[2] - BAND_Z_M < z < claim[3] + BAND_Z_M


def conflict(a: Claim, b: Claim) -> bool:
    """Two columns whose drones could come closer than the rule allows if flown at once."""
    near = axis_distance(a, b[0], b[1]) < CLEAR_XY_M + a[4] + b[4]
    return near and a[2] - BAND_Z_M < b[3] and b[2] - BAND_Z_M < a[3]


def hold_reason(drone_id: str, claim: Claim, traffic: Traffic,
                rule: AirspaceRule) -> str | None:
    """Why ``drone_id`` may not start flying its requested ``claim`` at ``traffic``'s frame;
    None when it may."""
    me = traffic.index(drone_id)
    heard = traffic.claims[me] if me is not None else None
    if heard is None or not same_column(heard, claim):
        return NOT_HEARD
    assert me is not None
    for j, other in enumerate(traffic.drone_ids):
        if j == me:
            continue
        theirs = traffic.claims[j]
        if theirs is not None and conflict(claim, theirs):
            gap = axis_distance(claim, theirs[0], theirs[1])
            if theirs[6]:
                what = "is lost: its column" if traffic.lost[j] else "flies a column"
                return f"{other} {what} {gap:.2f} m away"
            first = _goes_first((theirs, traffic.positions[j][2], other),
                                (claim, traffic.positions[me][2], drone_id))
            if first:
                return f"{other} {first} {gap:.2f} m away"
        if theirs is not None and theirs[6]:
            continue  # in a column of its own that leaves this one clear
        x, y, z = traffic.positions[j]
        if not _crosses(claim, z):
            continue
        vx, vy, _ = traffic.velocities[j]
        gap = axis_distance(claim, x, y)
        if theirs is not None:  # waiting to move: it settles over its column's axis, and may
            # swing as far past it as it is from it now (at rest at the turn of a swing)
            gap = min(gap, axis_distance(claim, theirs[0], theirs[1])
                      - math.hypot(x - theirs[0], y - theirs[1]))
        if gap < CLEAR_XY_M + claim[4] + rule.reach(math.hypot(vx, vy)):
            return f"{other} is {gap:.2f} m from the column at {z:.1f} m"
    return None


def _crosses(claim: Claim, z: float) -> bool:
    """A column that passes a drone hovering at altitude ``z`` [m] (not on the ground)."""
    return z > AIRBORNE_M and spans_altitude(claim, z)


def _goes_first(a: tuple[Claim, float, str], b: tuple[Claim, float, str]) -> str | None:
    """Of two conflicting requests (claim, the drone's altitude [m], its id), why ``a``'s goes
    first, or None when it does not: the one whose column passes the other drone waits for
    the one whose column does not (else each would wait for the other: a drone at 3.0 m
    asking to land beside one at 3.5 m that asked first); otherwise the earlier request, then
    the lower id."""
    (claim_a, z_a, id_a), (claim_b, z_b, id_b) = a, b
    a_crosses, b_crosses = _crosses(claim_a, z_b), _crosses(claim_b, z_a)
    if a_crosses != b_crosses:
        return "goes first: this column would pass it," if b_crosses else None
    return "asked first for a column" if (claim_a[5], id_a) < (claim_b[5], id_b) else None


def brake_reason(drone_id: str, altitude: float, ahead: np.ndarray, traffic: Traffic,
                 yielding: str | None = None) -> tuple[str, str] | None:
    """(the other drone, why) when a drone cruising at ``altitude`` [m] along ``ahead`` (rows
    x, y: its path from where it is to as far as it needs to stop, ``AirspaceRule.reach`` plus
    ``REACH_MARGIN_M``) must stop: another drone's column in use at that altitude lies on it.
    A drone already ``yielding`` to one keeps yielding while that column is in use."""
    points = np.asarray(ahead, float).reshape(-1, 2)
    for j, other in enumerate(traffic.drone_ids):
        theirs = traffic.claims[j]
        if other == drone_id or theirs is None or not theirs[6]:
            continue
        if not spans_altitude(theirs, altitude):
            continue
        gaps = np.hypot(points[:, 0] - theirs[0], points[:, 1] - theirs[1])
        if other == yielding or (len(gaps) and float(gaps.min()) < CLEAR_XY_M + theirs[4]):
            what = "lost drone" if traffic.lost[j] else "column"
            return other, f"{CRUISE_WAIT}{other}'s {what} ({float(gaps.min()):.2f} m)"
    return None
