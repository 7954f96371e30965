"""The world's ``Traffic`` (issue 17): every drone's true position and velocity and the column
it claims, as its agent's last command said, or, for a drone the world flies itself (failsafe),
the world's own column over it, down to the ground, until it has landed. Pure."""

from __future__ import annotations

import math
from collections.abc import Sequence

from common.messages import WORLD, Claim, Traffic
from common.ticks import TICK_FRAMES
from world.failsafe import Failsafe
from world.physics import BodyState

FAILSAFE_BRAKE_MPS2 = 1.0  # the deceleration a failsafe hold is counted on for its drift
FAILSAFE_MARGIN_M = 0.1  # a failsafe drone's column spreads this much beyond its drift


def traffic_due(frame: int) -> bool:
    """Whether the world publishes its traffic at ``frame`` (every tick's frame)."""
    return frame % TICK_FRAMES == 0


def failsafe_claim(fs: Failsafe, state: BodyState, since: int) -> Claim | None:
    """The column of a drone in failsafe: over its hold anchor, as wide as the drone may drift
    from it (where it is, plus its stopping distance), from the ground to above both; None
    once it has landed."""
    if fs.landed:
        return None
    x, y, z = state.position
    ax, ay, az = (float(v) for v in fs.anchor)
    speed = math.hypot(state.velocity[0], state.velocity[1])
    spread = (math.hypot(x - ax, y - ay) + speed**2 / (2 * FAILSAFE_BRAKE_MPS2)
              + FAILSAFE_MARGIN_M)
    return (ax, ay, 0.0, max(az, z), min(spread, 100.0), since, True)


def traffic_of(frame: int, sim_time: float, ids: Sequence[str], states: Sequence[BodyState],
               claims: Sequence[Claim | None], failsafes: Sequence[tuple[Failsafe, int] | None]
               ) -> Traffic:
    """The traffic of ``frame`` at ``sim_time`` [s]: drone ``ids[i]`` is at ``states[i]``, its
    agent claims ``claims[i]``, and ``failsafes[i]`` is the world's failsafe of it with the
    frame it engaged at (None: its agent flies it)."""
    out: list[Claim | None] = []
    for state, claim, fs in zip(states, claims, failsafes):
        out.append(claim if fs is None else failsafe_claim(fs[0], state, min(fs[1], frame)))
    return Traffic(WORLD, frame, sim_time, tuple(ids), tuple(s.position for s in states),
                   tuple(s.velocity for s in states), tuple(out),
                   tuple(fs is not None for fs in failsafes))
