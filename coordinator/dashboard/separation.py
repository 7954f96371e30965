"""The dashboard's watch of the separation between drones, from the states it hears."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.messages import DroneState
from common.separation import separation_values


@dataclass
class SeparationWatch:
    """The separation rule's lowest value (``common.separation``) between the drones' states
    of one control frame, as the dashboard heard them: its value, the pair and sim time [s]."""

    minimum: float = math.inf
    pair: tuple[str, str] | None = None
    sim_time: float | None = None
    _at: dict[str, tuple[int, tuple[float, float, float]]] = field(default_factory=dict)

    def on_state(self, msg: DroneState) -> None:
        self._at[msg.drone_id] = (msg.frame, msg.position)
        others = [d for d, (frame, _) in self._at.items()
                  if frame == msg.frame and d != msg.drone_id]
        if not others:
            return
        values = separation_values(np.array([msg.position, *(self._at[d][1] for d in others)]))
        k = int(np.argmin(values[0]))
        if values[0, k] < self.minimum:
            self.minimum, self.sim_time = float(values[0, k]), msg.sim_time
            first, second = sorted((msg.drone_id, others[k - 1]))
            self.pair = (first, second)
