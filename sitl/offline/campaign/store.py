"""A campaign's results on disk: a Parquet dataset of one row per flight, written as results arrive.

Layout of the output folder::

    DIR/campaign.json      the manifest: spec hash, name, version, flights in the plan
    DIR/spec.toml          the spec as given
    DIR/flights/part-*.parquet   the rows (read them with ``pyarrow.parquet.read_table(DIR / "flights")`` or
                                 ``pandas.read_parquet``)

Each batch of rows becomes one part file, written under a hidden name, flushed to disk and renamed into place, so
an interrupted client, a killed worker or a power cut leaves whole part files only (readers skip hidden files). A
finished run merges its parts into one file (:meth:`CampaignStore.compact`).
"""

from __future__ import annotations

import json
import os
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from sitl.offline.campaign.spec import COUNTS, FACTOR_DEFAULTS, LATER_FACTORS, VARIABLES, CampaignSpec

MANIFEST = "campaign.json"
SPEC_COPY = "spec.toml"
FLIGHTS = "flights"
COMPACTING = ".compacting.json"  # hidden: Parquet readers skip it
_STRING = pa.string()


class StoreError(ValueError):
    """An output folder that cannot take this campaign's rows; the message says why (nothing was changed)."""


def row_schema(spec: CampaignSpec) -> pa.Schema:
    """The columns of a row (docs/campaigns.md): identity, factors, draws, metrics, counts, bookkeeping."""
    columns = [
        ("flight_id", _STRING),
        ("cell", pa.int64()),
        ("draw", pa.int64()),
        ("gait", _STRING),
        ("period_s", pa.float64()),
        ("scale", pa.int64()),
        ("decoupler", _STRING),
        ("law", _STRING),
        ("feedforward", _STRING),
        ("reference", _STRING),
        ("world", _STRING),
        ("nav", _STRING),
        ("position_loop", _STRING),
        ("disturbance_rejection", _STRING),
        ("controller", _STRING),
        ("duration_s", pa.float64()),
    ]
    columns += [
        (name, pa.int64() if VARIABLES[name].is_seed else pa.float64()) for name in VARIABLES if name in spec.random
    ]
    columns += [(metric, pa.float64()) for metric in spec.metrics]
    columns += [(count, pa.int64()) for count in COUNTS]
    columns += [
        ("status", _STRING),
        ("reason", _STRING),
        ("wall_s", pa.float64()),
        ("worker", _STRING),
        ("version", _STRING),
        ("spec_hash", _STRING),
    ]
    return pa.schema(columns)


@dataclass
class CampaignStore:
    """The output folder of one campaign (see the module docstring)."""

    root: Path
    schema: pa.Schema

    @classmethod
    def open(cls, root: Path, spec: CampaignSpec, spec_text: str, version: str, resume: bool) -> CampaignStore:
        """Create ``root`` for ``spec``, or (``resume``) reopen it; refuses a folder of another campaign, or one
        that already has rows when not resuming."""
        manifest_path = root / MANIFEST
        if manifest_path.exists():
            try:
                manifest = json.loads(manifest_path.read_text())
                stored_hash = manifest["spec_hash"]
            except (OSError, ValueError, KeyError, TypeError) as error:
                raise StoreError(f"{manifest_path}: not a campaign manifest ({error})") from None
            if stored_hash != spec.spec_hash:
                raise StoreError(
                    f"{root} holds campaign {manifest.get('name')!r} with spec hash {stored_hash}; "
                    f"this spec's hash is {spec.spec_hash} (a changed spec, gait or world): use a new "
                    "--out"
                )
            if not resume:
                raise StoreError(
                    f"{root} already holds this campaign; pass --resume to fly only the missing "
                    "flights, or use a new --out"
                )
        elif root.exists() and any(root.iterdir()):
            raise StoreError(f"{root} exists and is not a campaign folder (no {MANIFEST}); use a new --out")
        (root / FLIGHTS).mkdir(parents=True, exist_ok=True)
        recover(root)
        if not manifest_path.exists():
            (root / SPEC_COPY).write_text(spec_text, encoding="utf-8")
            manifest = {
                "name": spec.name,
                "spec_hash": spec.spec_hash,
                "version": version,
                "flights_total": spec.flights_total,
                "source": spec.source,
            }
            _write_atomically(manifest_path, json.dumps(manifest, indent=1).encode())
        return cls(root, row_schema(spec))

    def stored_ids(self) -> set[str]:
        """``flight_id`` of every stored row."""
        if not _parts(self.root):
            return set()
        return set(pq.read_table(self.root / FLIGHTS, columns=["flight_id"]).column("flight_id").to_pylist())

    def append(self, rows: list[dict[str, Any]]) -> Path:
        """Store ``rows`` as one new part file (atomically); returns its path."""
        return self._write(pa.Table.from_pylist(rows, schema=self.schema), f"part-{uuid.uuid4().hex}.parquet")

    def compact(self) -> Path | None:
        """Merge the part files into one, sorted by ``flight_id`` (a finished run's many small batches become one
        file). A marker naming the merged file and the parts it replaces is written first, so an interruption at any
        point is repaired by :func:`recover` with every row present exactly once."""
        parts = _parts(self.root)
        if len(parts) <= 1:
            return None
        table = pq.read_table(self.root / FLIGHTS).sort_by("flight_id")
        name = f"part-{uuid.uuid4().hex}.parquet"
        marker = self.root / FLIGHTS / COMPACTING
        _write_atomically(marker, json.dumps({"merged": name, "parts": [p.name for p in parts]}).encode())
        merged = self._write(table, name)
        recover(self.root)
        return merged

    def _write(self, table: pa.Table, name: str) -> Path:
        hidden = self.root / FLIGHTS / f".{name}.tmp"
        pq.write_table(table, hidden)
        with open(hidden, "rb") as handle:
            os.fsync(handle.fileno())
        final = self.root / FLIGHTS / name
        os.replace(hidden, final)
        return final


def _parts(root: Path) -> list[Path]:
    return sorted((root / FLIGHTS).glob("part-*.parquet"))


def recover(root: Path) -> None:
    """Finish or undo an interrupted :meth:`CampaignStore.compact`: once the merged file is in place its parts go,
    before that the merge never happened."""
    marker = root / FLIGHTS / COMPACTING
    if not marker.exists():
        return
    plan = json.loads(marker.read_text())
    if (root / FLIGHTS / plan["merged"]).exists():
        for name in plan["parts"]:
            (root / FLIGHTS / name).unlink(missing_ok=True)
    marker.unlink()


def read_rows(root: Path) -> pa.Table:
    """Every stored row of the campaign in ``root``, sorted by ``flight_id``."""
    folder = root / FLIGHTS
    if not (root / MANIFEST).exists() or not folder.is_dir():
        raise StoreError(f"{root}: not a campaign folder (no {MANIFEST} and {FLIGHTS}/)")
    recover(root)
    parts = _parts(root)
    if not parts:
        raise StoreError(f"{root}: no flights stored yet")
    return pa.concat_tables([_with_later_factors(pq.read_table(p)) for p in parts], promote_options="default").sort_by(
        "flight_id"
    )


def _with_later_factors(table: pa.Table) -> pa.Table:
    """Rows stored before a factor existed flew its default: the column added with that value."""
    for name in LATER_FACTORS:
        if name not in table.column_names:
            table = table.append_column(pa.field(name, _STRING), pa.array([FACTOR_DEFAULTS[name]] * table.num_rows))
    return table


def read_manifest(root: Path) -> dict[str, Any]:
    """The campaign's manifest."""
    try:
        return json.loads((root / MANIFEST).read_text())
    except (OSError, ValueError) as error:
        raise StoreError(f"{root}: not a campaign folder ({error})") from None


def _write_atomically(path: Path, data: bytes) -> None:
    hidden = path.with_name(f".{path.name}.tmp")
    hidden.write_bytes(data)
    os.replace(hidden, path)
