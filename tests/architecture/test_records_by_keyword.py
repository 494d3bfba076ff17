"""Records are built by keyword: a call of one of the project's records (a ``NamedTuple`` or a ``@dataclass`` class,
or a class whose ``__init__`` takes that many values) passes at most ``MAX_POSITIONAL`` values by position. Past that
a reader cannot tell which value is which field, and a field inserted in the record shifts every later value
silently (issue 36: ``SensorConfig`` was built from 35 positional values). Read from the source of every package and
test, so such a call fails here before anything runs it."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("autopilot", "sitl", "gcs_scripts", "benchmarks", "tests")
#: The most values a record's constructor may take by position (the parameter table's rows take seven: a table).
MAX_POSITIONAL = 7


def _is_record(node: ast.ClassDef) -> bool:
    bases = {ast.unparse(base) for base in node.bases}
    decorators = {ast.unparse(d).split("(")[0] for d in node.decorator_list}
    init = any(isinstance(n, ast.FunctionDef) and n.name == "__init__" for n in node.body)
    return bool(bases & {"NamedTuple", "typing.NamedTuple"}) or "dataclass" in decorators or init


def _trees(root: Path = ROOT) -> dict[Path, ast.Module]:
    return {
        path: ast.parse(path.read_text()) for package in PACKAGES for path in sorted((root / package).rglob("*.py"))
    }


def project_records(trees: dict[Path, ast.Module]) -> set[str]:
    """Names of the classes defined in ``trees`` that are records or have an ``__init__``."""
    return {
        node.name
        for tree in trees.values()
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef) and _is_record(node)
    }


def positional_calls(source: str | ast.Module, records: set[str]) -> list[tuple[int, str, int]]:
    """(line, class, positional values) of each call in ``source`` of one of ``records`` with more than
    ``MAX_POSITIONAL`` positional values."""
    found = []
    for node in ast.walk(ast.parse(source) if isinstance(source, str) else source):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in records:
            positional = [a for a in node.args if not isinstance(a, ast.Starred)]
            if len(positional) > MAX_POSITIONAL:
                found.append((node.lineno, node.func.id, len(positional)))
    return found


def test_no_record_is_built_from_more_than_seven_positional_values() -> None:
    trees = _trees()
    records = project_records(trees)
    assert {"SensorConfig", "EstimatorConfig", "FlightOutcome", "LoopSetup", "VehicleProcess", "_FlightRow"} <= records
    offenders = [
        f"{path.relative_to(ROOT)}:{line} {name} from {count} positional values"
        for path, tree in trees.items()
        for line, name, count in positional_calls(tree, records)
    ]
    assert offenders == []


def test_the_check_sees_a_positional_record_and_passes_a_keyword_one() -> None:
    records = {"Pose"}
    assert positional_calls("p = Pose(1, 2, 3, 4, 5, 6, 7, 8)\n", records) == [(1, "Pose", 8)]
    assert positional_calls("p = Pose(1, 2, 3, 4, 5, 6, 7)\n", records) == []
    assert positional_calls("p = Pose(a=1, b=2, c=3, d=4, e=5, f=6, g=7, h=8)\n", records) == []
    assert positional_calls("p = Other(1, 2, 3, 4, 5, 6, 7, 8)\n", records) == []
