"""Campaigns on a real Dask cluster: a killed worker, an interrupted client, and the worker count change no row."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sitl.offline import sim_cli
from sitl.offline.campaign.cli import EXIT_INTERRUPTED
from sitl.offline.campaign.spec import load_spec
from tests.campaign.conftest import DaskCluster, campaign_client, small_spec
from tests.cli import run_main

pytestmark = pytest.mark.subprocess  # Dask schedulers, workers and campaign clients

#: Columns that say how a row was computed, not what: the only ones allowed to differ between runs.
TIMING = ("wall_s", "worker")
#: Flights of 5 s where the subject is which rows are stored, not what a flight does (a 20 s flight costs about
#: 0.2 s, a 5 s one 0.03 s: the test's time is then the processes' start-up).
SHORT_S = 5.0


def _rows(out: Path):
    return pq.read_table(out / "flights").sort_by("flight_id")


def _finish(client) -> dict:
    client.process.wait()
    lines = client.process.stdout.read().strip().splitlines()
    return json.loads(lines[-1])


@pytest.mark.long
def test_a_killed_worker_loses_no_flight(dask_cluster: DaskCluster, tmp_path: Path) -> None:
    spec = small_spec(tmp_path)
    plan = {f.flight_id for f in load_spec(spec).plan()}
    client = campaign_client(spec, tmp_path / "out", "--scheduler", dask_cluster.address)
    client.wait_for("stored ")
    dask_cluster.workers[0].kill_group()  # mid-run: its running task goes to the other worker
    summary = _finish(client)
    assert client.process.returncode == 0, "\n".join(client.lines)
    ids = _rows(tmp_path / "out").column("flight_id").to_pylist()
    assert sorted(ids) == sorted(plan) and len(ids) == len(set(ids)) == 32
    assert summary["flights_done"] == 32 and summary["flights_failed"] == 0
    statuses = set(_rows(tmp_path / "out").column("status").to_pylist())
    assert statuses == {"ok"}


@pytest.mark.long
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGKILL])
def test_an_interrupted_or_killed_client_keeps_stored_rows_and_resume_flies_the_rest(
    signum: int, dask_cluster: DaskCluster, tmp_path: Path
) -> None:
    # 128 flights in 64 tasks: the signal lands mid-run (after the first stored task, about 2 s of flying remain)
    spec = small_spec(tmp_path, draws=16, batch_flights=2, duration_s=SHORT_S)
    plan = {f.flight_id for f in load_spec(spec).plan()}
    out = tmp_path / "out"
    client = campaign_client(spec, out, "--scheduler", dask_cluster.address)
    client.wait_for("stored ")
    client.process.send_signal(signum)
    client.process.wait()
    kept = _rows(out).column("flight_id").to_pylist()
    assert 0 < len(kept) < 128 and len(set(kept)) == len(kept)
    if signum == signal.SIGINT:  # Ctrl-C: a clean stop, with its summary
        first = json.loads(client.process.stdout.read().strip().splitlines()[-1])
        assert client.process.returncode == EXIT_INTERRUPTED and first["interrupted"]
        assert first["flights_done"] == len(kept)
    else:
        assert client.process.returncode == -signal.SIGKILL
    resumed = campaign_client(spec, out, "--scheduler", dask_cluster.address, "--resume")
    second = _finish(resumed)
    assert resumed.process.returncode == 0, "\n".join(resumed.lines)
    assert second["flights_done"] == 128 and not second["interrupted"]
    ids = _rows(out).column("flight_id").to_pylist()
    assert sorted(ids) == sorted(plan) and len(ids) == len(set(ids))
    assert set(kept) <= set(ids)


def _group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group ``pgid``: a client started in its own session and everything it
    started (a local cluster's nannies and workers stay in its group)."""
    members = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            members.append(int(entry.name))
    return members


@pytest.mark.long
@pytest.mark.parametrize("moment", ["starting the cluster", "flying"])
def test_sigterm_ends_the_client_and_its_local_cluster_within_5_s(moment: str, tmp_path: Path) -> None:
    spec = small_spec(tmp_path, draws=16, batch_flights=2, duration_s=SHORT_S)
    out = tmp_path / "out"
    client = campaign_client(spec, out, "--workers", "2")
    client.wait_for("campaign: starting a local cluster" if moment == "starting the cluster" else "stored ")
    deadline = time.monotonic() + 5.0  # the promise under test: the client and its cluster gone within 5 s
    client.process.send_signal(signal.SIGTERM)
    client.process.wait(timeout=5.0)
    assert client.process.returncode == 143, "\n".join(client.lines)
    # No nanny, no worker left behind: a killed worker may take a moment to leave the process table.
    while (left := _group_members(client.process.pid)) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert left == []
    assert not any("Traceback" in line for line in client.lines), "\n".join(client.lines)
    if moment == "flying":
        kept = _rows(out).column("flight_id").to_pylist()
        assert 0 < len(kept) < 128 and len(set(kept)) == len(kept)


@pytest.mark.long
def test_the_same_rows_from_one_and_two_workers(tmp_path: Path) -> None:
    spec = small_spec(tmp_path, duration_s=SHORT_S)
    tables = {}
    for workers in (1, 2):
        out = tmp_path / f"out{workers}"
        client = campaign_client(spec, out, "--workers", str(workers))
        summary = _finish(client)
        assert client.process.returncode == 0 and summary["flights_done"] == 32, "\n".join(client.lines)
        tables[workers] = _rows(out)
    columns = [c for c in tables[1].column_names if c not in TIMING]
    assert tables[1].select(columns).equals(tables[2].select(columns))
    assert len({w for w in tables[2].column("worker").to_pylist()}) == 2  # both workers flew
    report = run_main(sim_cli.main, "campaign", "report", str(tmp_path / "out2"), "--json")
    assert report.returncode == 0, report.stderr
    data = json.loads(report.stdout)
    assert [c["claim"] for c in data["claims"]] == ["claim 1", "claim 2", "claim 3"]
    assert data["claims"][0]["pairs_description"]["pairs"] == 16 and data["rows"] == 32
    assert all(Path(f).is_file() for f in data["figures"]) and Path(data["markdown_path"]).is_file()


def test_a_batch_whose_worker_dies_twice_is_stored_as_failed_with_the_reason(tmp_path: Path) -> None:
    import os

    from sitl.offline.campaign.runner import _rows_of, dask_client
    from sitl.offline.campaign.spec import example_text, spec_from_text

    spec = spec_from_text(example_text("small"), "small")
    batch = spec.plan()[:3]
    with dask_client(None, 1) as client:
        dying = client.submit(os._exit, 1, pure=False)  # a real task that kills its real worker, every time
        rows = _rows_of(dying, batch, "v", spec.spec_hash)
    assert [r["flight_id"] for r in rows] == [f.flight_id for f in batch]
    assert {r["status"] for r in rows} == {"failed"}
    assert all("KilledWorker" in r["reason"] and "2 different workers" in r["reason"] for r in rows)
