"""``tiltrotor-sim servo-sweep``: the three feed-forwards of the modified decoupler against a tilt-servo lag.

Each lag τ is a world that is the seed's ideal one but for a first-order tilt servo of time constant τ (no rate limit,
no travel limit). In it the conventional decoupler and the modified one with each feed-forward (``preview``: the
gait's command, zero phase; ``causal``; ``servo``: the tilt the servo model reaches, zero phase; docs/control.md) fly
one reference; the table gives each sup error and the modified / conventional ratio (below 1: the modified decoupler
helps). The conventional decoupler has no feed-forward, so it flies once per lag.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace

from autopilot.controller import ControlChoice
from autopilot.decoupler import FEEDFORWARDS
from autopilot.gaits import load_gait
from autopilot.singularity import flying_scale
from autopilot.vehicle_parameters import SEED
from sitl.closed_loop import FlightConfig, fly
from sitl.world import IDEAL
from sitl.world.profile import Servo

DEFAULT_LAGS_MS = (10.0, 20.0, 35.0, 50.0, 75.0, 100.0, 150.0)


@dataclass(frozen=True)
class SweepRow:
    """One lag: τ [ms], the conventional decoupler's sup error [m] and, per feed-forward, the modified one's [m]."""

    lag_ms: float
    conventional_m: float
    modified_m: dict[str, float]

    def ratio(self, feedforward: str) -> float:
        """Modified / conventional sup error with ``feedforward``."""
        return self.modified_m[feedforward] / self.conventional_m


def servo_sweep(
    lags_ms: tuple[float, ...] = DEFAULT_LAGS_MS,
    gait_name: str = "walk",
    period_s: float = 1.0,
    reference: str = "circle",
    duration_s: float = 60.0,
) -> list[SweepRow]:
    """Fly the sweep (module docstring); lags must be > 0 [ms]."""
    if not lags_ms or any(not lag > 0.0 for lag in lags_ms):
        raise ValueError(f"servo lags must be > 0 ms, got {list(lags_ms)}")
    gait = load_gait(gait_name).with_period(period_s)
    gait = gait.with_scale(flying_scale(gait, SEED))  # as `tiltrotor-sim fly` scales it (--scale auto)
    rows = []
    for lag in lags_ms:
        world = replace(IDEAL, name=f"ideal, servo {lag:g} ms", servo=Servo(lag / 1000.0))

        def sup_error_m(decoupler: str, feedforward: str = "preview", world=world) -> float:
            flight = fly(
                gait,
                reference,
                FlightConfig(
                    choice=ControlChoice(decoupler=decoupler, feedforward=feedforward),
                    world=world,
                    duration_s=duration_s,
                ),
            )
            return flight.metrics.sup_error_m

        modified = {ff: sup_error_m("modified", ff) for ff in FEEDFORWARDS}
        rows.append(SweepRow(lag, sup_error_m("conventional"), modified))
    return rows


def sweep_markdown(rows: list[SweepRow]) -> str:
    """The sweep as a Markdown table: sup errors [mm] and the modified / conventional ratio per feed-forward."""
    names = list(FEEDFORWARDS)
    lines = [
        "| servo lag [ms] | conventional [mm] | "
        + " | ".join(f"modified, {n} [mm] (ratio)" for n in names)
        + " | best |",
        "|---" * (len(names) + 3) + "|",
    ]
    for row in rows:
        cells = " | ".join(f"{1000 * row.modified_m[n]:.3g} ({row.ratio(n):.3f})" for n in names)
        best = min(names, key=row.ratio)
        lines.append(f"| {row.lag_ms:g} | {1000 * row.conventional_m:.3g} | {cells} | {best} |")
    return "\n".join(lines) + "\n"


def sweep_json(rows: list[SweepRow]) -> str:
    """The sweep as JSON (errors in m, ratios)."""
    return json.dumps([{**asdict(r), "ratio": {n: r.ratio(n) for n in FEEDFORWARDS}} for r in rows])
