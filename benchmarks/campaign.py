"""Campaign throughput on Dask: flights per second on 1 and on 2 local workers, and the scheduling overhead per flight.

One run prints:
- the baseline: the same flights flown one after another in this process, without Dask (compute per flight);
- flights/s of ``run_campaign`` on a ``LocalCluster`` of 1 and of 2 worker processes (one thread each; the workers
  have loaded the compiled code before the clock starts; cluster start-up is printed apart), and the scaling; 1 and 2
  workers alternate, ``--repeats`` times, and the medians are reported;
- the scheduling overhead per flight on 1 worker: (wall time − the flights' own compute) / flights, as a share of the
  compute of one flight (the flights are ``--duration`` s long, 60 s by default).

Last lines: ``campaign_flights_per_s_1 X``, ``campaign_flights_per_s_2 X``, ``campaign_scaling X`` (target ≥ 1.8),
``campaign_overhead_per_flight_fraction X`` (target ≤ 0.05).

    python benchmarks/campaign.py [--flights 128] [--duration 60] [--nav truth|ekf] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from sitl.offline.campaign.flights import fly_batch, package_version
from sitl.offline.campaign.runner import dask_client, run_campaign
from sitl.offline.campaign.spec import spec_from_text
from sitl.offline.campaign.store import CampaignStore, read_rows
from sitl.offline.paper import warm_up

SPEC = """
[campaign]
name = "benchmark"
duration_s = {duration}
draws = {draws}
seed = 1
[factors]
gait = ["walk", "trot"]
decoupler = ["conventional", "modified"]
world = "realistic"
nav = "{nav}"
[random.wind_speed_m_s]
distribution = "uniform"
low = 0.0
high = 5.0
[random.turbulence_seed]
distribution = "seed"
[random.sensor_seed]
distribution = "seed"
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--flights", type=int, default=128, help="flights per measurement (a multiple of 4)")
    parser.add_argument("--duration", type=float, default=60.0, help="flight time [s] (default 60)")
    parser.add_argument("--nav", choices=("truth", "ekf"), default="truth")
    parser.add_argument("--repeats", type=int, default=3, help="measurements per worker count (medians reported)")
    args = parser.parse_args()
    text = SPEC.format(duration=args.duration, draws=max(1, args.flights // 4), nav=args.nav)
    spec = spec_from_text(text, "benchmark")
    plan = spec.plan()
    warm_up()
    start = time.perf_counter()
    rows = fly_batch(plan, spec.metrics, package_version(), spec.spec_hash)
    serial_s = time.perf_counter() - start
    compute_s = sum(r["wall_s"] for r in rows) / len(rows)
    print(
        f"baseline: {len(plan)} flights of {args.duration:g} s ({args.nav}, realistic world) in this process, "
        f"no Dask: {serial_s:.2f} s, {len(plan) / serial_s:.2f} flights/s, {compute_s * 1e3:.1f} ms of compute "
        "per flight"
    )
    rates: dict[int, list[float]] = {1: [], 2: []}
    overheads: list[float] = []
    for _ in range(args.repeats):  # alternate 1 and 2 workers so that drift of the machine hits both alike
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as folder:
                started = time.perf_counter()
                with dask_client(None, workers) as client:
                    client.run(warm_up)  # type: ignore[attr-defined]
                    startup_s = time.perf_counter() - started
                    store = CampaignStore.open(Path(folder) / "out", spec, text, package_version(), resume=False)
                    summary = run_campaign(spec, store, client, progress="none")
                    stored = read_rows(Path(folder) / "out").to_pylist()
            assert summary.flights_done == len(plan) and summary.flights_failed == 0
            rates[workers].append(len(plan) / summary.wall_s)
            flight_compute_s = sum(r["wall_s"] for r in stored)
            line = (
                f"{workers} worker(s): cluster up and warm in {startup_s:.1f} s; {len(plan)} flights in "
                f"{summary.wall_s:.2f} s = {rates[workers][-1]:.2f} flights/s (their own compute "
                f"{flight_compute_s:.2f} s)"
            )
            if workers == 1:
                overheads.append((summary.wall_s - flight_compute_s) / len(plan))
                line += f"; overhead {overheads[-1] * 1e3:.2f} ms per flight"
            print(line, flush=True)
    rate_1, rate_2 = statistics.median(rates[1]), statistics.median(rates[2])
    overhead = statistics.median(overheads)
    print(
        f"medians of {args.repeats}: {rate_1:.2f} flights/s on 1 worker, {rate_2:.2f} on 2; overhead "
        f"{overhead * 1e3:.2f} ms per flight = {overhead / compute_s:.1%} of a {args.duration:g} s flight's compute"
    )
    print(f"campaign_flights_per_s_1 {rate_1:.3f}")
    print(f"campaign_flights_per_s_2 {rate_2:.3f}")
    print(f"campaign_scaling {rate_2 / rate_1:.3f}")
    print(f"campaign_overhead_per_flight_fraction {overhead / compute_s:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
