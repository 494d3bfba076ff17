"""The pacer: how many ticks of flight are due at a wall instant, so that sim time runs at ``speedup`` × wall time.

Pure arithmetic on the instants it is handed (wall seconds from ``time.monotonic``, sim seconds from the vehicle):
the process asks :meth:`Pacer.plan` each turn of its loop, advances what it says, and waits what :meth:`Pacer.wait_s`
says (incoming datagrams end the wait at once). A vehicle behind its clock catches up, by up to
:func:`catch_up_limit_s`; beyond that the pacer re-anchors its clock (and the process warns "SITL lagging").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_BATCH_TICKS = 20  # at most 20 ms of sim time between two looks at the link (more at high speedup: below)
MAX_WAIT_S = 0.01  # the longest wait between two looks at the clock [wall s]
LAG_WARNING_INTERVAL_S = 10.0  # at most one "SITL lagging" per this [wall s]


def catch_up_limit_s(speedup: float) -> float:
    """How far [sim s] the vehicle may fall behind its clock and still catch up; beyond it re-anchors (SITL lagging).
    So in any wall window, sim time advanced ≤ speedup × window + this."""
    return max(1.0, 0.25 * speedup)


@dataclass(frozen=True)
class Plan:
    """One turn: the sim time the clock asks for [s], the ticks due, how many to advance now (0: wait) and how many
    the loop waits for."""

    target_sim_s: float
    due: int
    ticks: int
    wanted: int


class Pacer:
    """The clock's anchors (a wall instant and the sim time it maps to) and the batch sizes for ``speedup``."""

    def __init__(self, speedup: float, step_s: float) -> None:
        self.step_s = step_s
        self.wall_start = 0.0
        self.sim_start = 0.0
        self._lag_warned_wall = -math.inf
        self._set_batches(speedup)

    def _set_batches(self, speedup: float) -> None:
        self.speedup = speedup
        # At high speedup, look at the link every 1 ms of wall time rather than every 20 ms of sim time.
        self.max_batch_ticks = max(MAX_BATCH_TICKS, int(speedup))
        # Wake at most about once per wall millisecond when keeping up (at 1x: every tick).
        self.min_batch_ticks = max(1, min(self.max_batch_ticks, int(speedup * 1e-3 / self.step_s)))

    def set_speedup(self, speedup: float, now_wall_s: float, sim_s: float) -> None:
        """Run at ``speedup`` from now on (SIM_SPEEDUP set while running): the clock is anchored again at ``sim_s``, so
        sim time neither jumps nor owes the old rate's backlog."""
        self._set_batches(speedup)
        self.start(now_wall_s, sim_s)

    def start(self, now_wall_s: float, sim_s: float) -> None:
        """Anchor the clock: ``sim_s`` is now."""
        self.wall_start, self.sim_start = now_wall_s, sim_s

    def plan(self, now_wall_s: float, sim_s: float, next_telemetry_s: float) -> Plan:
        """What is due at ``now_wall_s`` with the vehicle at ``sim_s``. A batch ends on the next telemetry instant (so
        messages carry their exact due times) and is at most ``max_batch_ticks``; the loop waits for
        ``min_batch_ticks`` to be due unless a telemetry instant comes first."""
        target = self.sim_start + self.speedup * (now_wall_s - self.wall_start)
        due = int((target - sim_s) / self.step_s + 1e-9)
        ahead = (next_telemetry_s - sim_s) / self.step_s  # inf when nothing streams
        longest = max(1, math.ceil(ahead - 1e-6)) if ahead < self.max_batch_ticks else self.max_batch_ticks
        wanted = min(self.min_batch_ticks, longest)
        return Plan(target, due, min(due, longest) if due >= wanted else 0, wanted)

    def wait_s(self, plan: Plan, sim_s: float) -> float:
        """How long to wait after ``plan`` was carried out (the vehicle now at ``sim_s``) [wall s]: none while ticks
        are still due, else until the wanted ticks are."""
        if plan.ticks and plan.due - plan.ticks >= 1:
            return 0.0
        return max(0.0, min(MAX_WAIT_S, (sim_s + plan.wanted * self.step_s - plan.target_sim_s) / self.speedup))

    def lagging(self, now_wall_s: float, plan: Plan, sim_s: float) -> float | None:
        """After a batch: when the vehicle is further behind than :func:`catch_up_limit_s`, re-anchor the clock (it does
        not try to catch up forever) and return how far behind it was [sim s] if a warning is due (one per
        ``LAG_WARNING_INTERVAL_S``); else None."""
        behind = plan.target_sim_s - sim_s
        if behind <= catch_up_limit_s(self.speedup):
            return None
        self.start(now_wall_s, sim_s)
        if now_wall_s - self._lag_warned_wall <= LAG_WARNING_INTERVAL_S:
            return None
        self._lag_warned_wall = now_wall_s
        return behind

    def achieved_speedup(self, now_wall_s: float, sim_s: float) -> float:
        """Sim seconds per wall second since the clock was last anchored (0 before any wall time passed)."""
        elapsed = now_wall_s - self.wall_start
        return (sim_s - self.sim_start) / elapsed if elapsed > 0 else 0.0
