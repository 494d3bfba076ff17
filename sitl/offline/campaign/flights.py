"""What a worker does: fly planned flights and turn each into a stored row (the columns are :mod:`.store`'s).

A flight that raises becomes a ``failed`` row with the reason; the others of its batch fly on. Nothing here talks to
Dask, so a batch can be flown (and tested) in any process.
"""

from __future__ import annotations

import dataclasses
import os
import socket
import time
from typing import Any

from autopilot.gains import control_spec
from sitl.closed_loop import FlightConfig
from sitl.offline.campaign.spec import COUNTS, PlannedFlight

STATUS_OK = "ok"
STATUS_FAILED = "failed"
_warm = False  # this process has loaded the compiled closed loop


def identity_columns(flight: PlannedFlight) -> dict[str, Any]:
    """The columns that say which flight a row is: its id, cell and draw indices, factors and drawn values."""
    cell = dataclasses.asdict(flight.cell)
    return {
        "flight_id": flight.flight_id,
        "cell": cell.pop("index"),
        "draw": flight.draw.index,
        **cell,
        "duration_s": flight.duration_s,
        **flight.draw.values(),
    }


def fly_planned(flight: PlannedFlight, metrics: tuple[str, ...]) -> dict[str, Any]:
    """Fly one planned flight in this process; the row with ``metrics`` and every count, or a failed row."""
    from sitl.closed_loop import fly

    row = identity_columns(flight)
    start = time.perf_counter()
    try:
        gait = flight.gait if flight.draw.start_phase is None else flight.gait.with_start_phase(flight.draw.start_phase)
        cell = flight.cell
        result = fly(
            gait,
            cell.reference,
            FlightConfig(
                choice=cell.choice,
                world=flight.draw.world(flight.world),
                nav=cell.nav,
                duration_s=flight.duration_s,
                spec=control_spec(cell.position_loop, cell.disturbance_rejection),
                log_rate_hz=100.0,
                sensor_seed=flight.draw.sensor_seed or 0,
            ),
        )
        outcome = dataclasses.asdict(result.outcome())
        row.update({m: float(outcome[m]) for m in metrics})
        row.update({c: int(outcome[c]) for c in COUNTS})
        row.update(status=STATUS_OK, reason="")
    except Exception as error:
        row.update(status=STATUS_FAILED, reason=f"{type(error).__name__}: {error}")
    row["wall_s"] = time.perf_counter() - start
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def fly_batch(flights: list[PlannedFlight], metrics: tuple[str, ...], version: str, spec_hash: str) -> list[dict]:
    """Fly a batch in order; one row per flight, stamped with the package ``version`` and ``spec_hash``. The first
    batch of a process first loads the compiled code (outside every flight's ``wall_s``)."""
    global _warm
    if not _warm:
        from sitl.offline.paper import warm_up

        warm_up()
        _warm = True
    rows = [fly_planned(f, metrics) for f in flights]
    for row in rows:
        row.update(version=version, spec_hash=spec_hash)
    return rows


def failed_rows(flights: list[PlannedFlight], reason: str, version: str, spec_hash: str) -> list[dict]:
    """Rows recording that ``flights`` could not be flown (e.g. their worker died on both tries)."""
    return [
        {
            **identity_columns(f),
            "status": STATUS_FAILED,
            "reason": reason,
            "wall_s": 0.0,
            "worker": "",
            "version": version,
            "spec_hash": spec_hash,
        }
        for f in flights
    ]
