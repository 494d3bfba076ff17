"""The Parquet store: whole part files only, refusals that change nothing, readable by pyarrow and pandas."""

from __future__ import annotations

import json

import pandas as pd
import pyarrow.parquet as pq
import pytest

from sitl.offline.campaign.flights import failed_rows, identity_columns
from sitl.offline.campaign.spec import example_text, spec_from_text
from sitl.offline.campaign.store import FLIGHTS, CampaignStore, StoreError, read_rows

SMALL = example_text("small")


def _ok_row(flight, spec, error: float) -> dict:
    return {
        **identity_columns(flight),
        **{m: error for m in spec.metrics},
        "singular_events": 0,
        "clipped_events": 0,
        "non_finite_events": 0,
        "rotor_saturated_steps": 0,
        "refused_setpoints": 0,
        "tilt_limited_events": 0,
        "ticks": 1000,
        "status": "ok",
        "reason": "",
        "wall_s": 0.1,
        "worker": "w",
        "version": "v",
        "spec_hash": spec.spec_hash,
    }


def test_rows_are_stored_in_part_files_that_pyarrow_and_pandas_read(tmp_path) -> None:
    spec = spec_from_text(SMALL, "small")
    plan = spec.plan()
    store = CampaignStore.open(tmp_path / "out", spec, SMALL, "v", resume=False)
    store.append([_ok_row(f, spec, 0.5) for f in plan[:3]])
    store.append(failed_rows(plan[3:5], "KilledWorker: two workers died", "v", spec.spec_hash))
    (tmp_path / "out" / FLIGHTS / ".part-interrupted.parquet.tmp").write_bytes(b"half a file")
    assert store.stored_ids() == {f.flight_id for f in plan[:5]}
    table = read_rows(tmp_path / "out")
    assert table.num_rows == 5 and table.column("flight_id").to_pylist() == sorted(f.flight_id for f in plan[:5])
    frame = pd.read_parquet(tmp_path / "out" / FLIGHTS)
    assert len(frame) == 5 and frame["sup_error_m"].isna().sum() == 2
    assert set(frame.loc[frame.status == "failed", "reason"]) == {"KilledWorker: two workers died"}
    assert pq.read_schema(next((tmp_path / "out" / FLIGHTS).glob("part-*.parquet"))) == store.schema


def test_the_store_refuses_what_would_mix_campaigns_and_changes_nothing(tmp_path) -> None:
    spec = spec_from_text(SMALL, "small")
    out = tmp_path / "out"
    CampaignStore.open(out, spec, SMALL, "v", resume=False)
    before = sorted(p.name for p in out.rglob("*"))
    with pytest.raises(StoreError, match="pass --resume"):
        CampaignStore.open(out, spec, SMALL, "v", resume=False)
    other = spec_from_text(SMALL.replace("seed = 7", "seed = 8"), "small")
    with pytest.raises(StoreError, match="spec hash"):
        CampaignStore.open(out, other, SMALL, "v", resume=True)
    assert sorted(p.name for p in out.rglob("*")) == before
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not a campaign folder"):
        CampaignStore.open(tmp_path / "busy", spec, SMALL, "v", resume=False)
    assert sorted(p.name for p in (tmp_path / "busy").iterdir()) == ["notes.txt"]


def test_compaction_merges_the_parts_and_an_interrupted_one_is_repaired(tmp_path) -> None:
    spec = spec_from_text(SMALL, "small")
    plan = spec.plan()
    store = CampaignStore.open(tmp_path / "out", spec, SMALL, "v", resume=False)
    for i in range(0, 12, 3):
        store.append([_ok_row(f, spec, 0.5) for f in plan[i : i + 3]])
    before = read_rows(tmp_path / "out")
    merged = store.compact()
    assert [p.name for p in (tmp_path / "out" / FLIGHTS).glob("part-*")] == [merged.name]
    assert read_rows(tmp_path / "out").equals(before)
    # interrupted after the merged file was renamed into place, before its parts were deleted: both are on disk
    store.append([_ok_row(f, spec, 0.5) for f in plan[12:14]])
    parts = sorted(p.name for p in (tmp_path / "out" / FLIGHTS).glob("part-*"))
    both = read_rows(tmp_path / "out")
    copy = store._write(both, "part-merged.parquet")
    (tmp_path / "out" / FLIGHTS / ".compacting.json").write_text(json.dumps({"merged": copy.name, "parts": parts}))
    assert read_rows(tmp_path / "out").equals(both)  # read_rows repairs first: each row once
    assert [p.name for p in (tmp_path / "out" / FLIGHTS).glob("part-*")] == ["part-merged.parquet"]
    # interrupted before the merged file existed: the marker is dropped and nothing else changes
    (tmp_path / "out" / FLIGHTS / ".compacting.json").write_text(
        json.dumps({"merged": "part-x.parquet", "parts": ["part-merged.parquet"]})
    )
    assert store.stored_ids() == {f.flight_id for f in plan[:14]}
    CampaignStore.open(tmp_path / "out", spec, SMALL, "v", resume=True)
    assert not (tmp_path / "out" / FLIGHTS / ".compacting.json").exists()
    assert read_rows(tmp_path / "out").equals(both)
