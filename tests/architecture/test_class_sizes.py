"""No class grows into a god object: every class of the packages fits ``MAX_CLASS_LINES``, and the classes the house
issues split have their own, lower budgets (issue 36: ``VehicleProcess`` was 436 lines, ``ModeLogic`` one class of
36 fields and 34 methods). Read from the source, so a class that outgrows its budget fails here."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("autopilot", "sitl", "gcs_scripts")
MAX_CLASS_LINES = 300
#: (file, class) → its budget [lines, docstring and blank lines included].
BUDGETS = {
    ("sitl/mavlink/process.py", "VehicleProcess"): 250,
    ("autopilot/modes/logic.py", "ModeLogic"): 290,
}


def class_lines(root: Path = ROOT) -> dict[tuple[str, str], int]:
    """Every class of the packages under ``root`` by (file, name), with its length in lines."""
    sizes = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ClassDef):
                    assert node.end_lineno is not None
                    sizes[(path.relative_to(root).as_posix(), node.name)] = node.end_lineno - node.lineno + 1
    return sizes


def test_every_class_fits_its_budget() -> None:
    sizes = class_lines()
    assert set(BUDGETS) <= set(sizes), "a budgeted class moved: update BUDGETS"
    over = {key: n for key, n in sizes.items() if n > BUDGETS.get(key, MAX_CLASS_LINES)}
    assert not over, f"classes over their budget (lines): {over}"


def test_the_size_check_sees_a_long_class(tmp_path: Path) -> None:
    package = tmp_path / "autopilot"
    package.mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_CLASS_LINES + 5))
    (package / "big.py").write_text(f"class Big:\n{body}\n")
    assert class_lines(tmp_path)[("autopilot/big.py", "Big")] == MAX_CLASS_LINES + 6
