"""The bounds a drone agent sets its own planning and following: iterations and CPU time.

The agent answers every control frame, so each frame's share of planning (one step of a
planning job, ``agents.legs.plan_legs``) and of following (``agents.follow.follow_step``) must
end in time: a step may run at most ``STEP_ITERATIONS`` iterations of the loops it passes
through and ``STEP_CPU_S`` of the thread's CPU time, and a planning job at most ``JOB_STEPS``
steps and ``JOB_CPU_S`` of CPU time in all. The loops count their iterations on a ``Budget``
(``tick``) and, every ``CHECK_EVERY`` of them, read its CPU clock; past a bound, ``Overrun``
says which was passed, where and after how much. The navigator then drops the job, holds and
plans again (``agents.navigator``).

CPU time is the thread's own (``time.thread_time``): the wall clock would count the other
processes a loaded machine runs, and the sim clock stands still while the world waits for this
agent. Pure code is handed the clock, so tests can pass one that says what they want. The
bounds are far above what any step has been measured to need (a slice of RRT* samples takes a
few tens of milliseconds; the costliest steps measured, the last slices of attempts on an
enclosed goal, about 0.1 s), so a run where none fires plans exactly as without them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

STEP_CPU_S = 0.4  # thread CPU time [s] of one step (the world waits 0.5 s of wall time)
STEP_ITERATIONS = 200_000  # loop iterations of one step (a slice of RRT* draws 256 samples)
JOB_CPU_S = 30.0  # thread CPU time [s] of a whole planning job (all attempts, all legs)
JOB_STEPS = 4_800  # steps of a planning job: 100 sim s at 48 frames a second
CHECK_EVERY = 16  # iterations between readings of the CPU clock


class Overrun(Exception):
    """A step or a job went past one of its bounds; the message says which, where and after
    how many iterations."""


@dataclass
class Budget:
    """The bounds of one planning job (or of the following), counted step by step on ``cpu``
    (thread CPU time [s])."""

    cpu: Callable[[], float] = time.thread_time
    step_cpu_s: float = STEP_CPU_S
    step_iterations: int = STEP_ITERATIONS
    job_cpu_s: float = JOB_CPU_S
    job_steps: int = JOB_STEPS
    steps: int = 0  # steps begun
    iterations: int = 0  # of the current step
    spent_s: float = 0.0  # CPU time of the steps ended
    _began: float = 0.0  # CPU clock at the start of the current step
    _deadline: float = math.inf  # CPU clock at which the current step is over its bound
    _next_check: int = 1  # the iteration count at which the CPU clock is read next

    def begin(self) -> None:
        """A new step begins (``Overrun`` if the job already took all its steps)."""
        if self.steps >= self.job_steps:
            raise Overrun(f"the job took {self.steps} steps, its bound")
        self.steps += 1
        self.iterations, self._next_check = 0, 1
        self._began = self.cpu()
        self._deadline = self._began + min(self.step_cpu_s, self.job_cpu_s - self.spent_s)

    def end(self) -> None:
        """The current step is over: its CPU time counts towards the job's."""
        self.spent_s += max(self.cpu() - self._began, 0.0)
        self._deadline = math.inf

    def tick(self, where: str, n: int = 1) -> None:
        """``n`` more iterations at ``where``; every ``CHECK_EVERY`` of them (and at the
        first), the CPU clock is read. Raises ``Overrun`` past a bound."""
        self.iterations += n
        if self.iterations > self.step_iterations:
            raise Overrun(f"{where}: more than {self.step_iterations} iterations in one step")
        if self.iterations >= self._next_check or n > 1:
            self._next_check = self.iterations + CHECK_EVERY
            self.check(where)

    def check(self, where: str) -> None:
        """Raise ``Overrun`` if the step is past its CPU time (or the job past its own)."""
        now = self.cpu()
        if now > self._deadline:
            if self.spent_s + now - self._began > self.job_cpu_s:
                raise Overrun(f"{where}: the job took more than {self.job_cpu_s:g} s of CPU "
                              f"time after {self.iterations} iterations of this step")
            raise Overrun(f"{where}: the step took more than {1e3 * self.step_cpu_s:.0f} ms "
                          f"of CPU time after {self.iterations} iterations")


def unbounded() -> Budget:
    """A budget nothing overruns: for callers outside an agent's loop (benchmarks, figures)."""
    return Budget(step_cpu_s=math.inf, step_iterations=2**62, job_cpu_s=math.inf,
                  job_steps=2**62)
