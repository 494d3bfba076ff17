"""The layers import downward only: ``autopilot`` (pure computation) imports neither ``sitl`` nor ``gcs_scripts``;
``sitl`` (the simulator and the vehicle process) never imports ``gcs_scripts``. Read from the source (every import
statement, also those inside functions), so a forbidden import fails here before anything runs it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: package → the packages it must not import.
FORBIDDEN = {
    "autopilot": ("sitl", "gcs_scripts", "tests", "benchmarks"),
    "sitl": ("gcs_scripts", "tests", "benchmarks"),
    "gcs_scripts": ("tests", "benchmarks"),
}


def imported_packages(source: str) -> set[tuple[int, str]]:
    """(line, top-level package) of every absolute import in ``source``."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {(node.lineno, alias.name.split(".")[0]) for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add((node.lineno, node.module.split(".")[0]))
    return found


def violations(package: str) -> list[str]:
    """``path:line imports X`` for each forbidden import under ``package``."""
    out = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for line, imported in sorted(imported_packages(path.read_text())):
            if imported in FORBIDDEN[package]:
                out.append(f"{path.relative_to(ROOT)}:{line} imports {imported}")
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_the_package_imports_no_layer_above_it(package: str) -> None:
    assert violations(package) == []


def test_the_check_sees_a_forbidden_import_anywhere_in_a_file() -> None:
    source = "import numpy\n\ndef f():\n    from sitl.physics import STATE\n    import gcs_scripts.fly\n"
    assert imported_packages(source) == {(1, "numpy"), (4, "sitl"), (5, "gcs_scripts")}
    relative = "from . import sibling\nfrom .module import name\n"
    assert imported_packages(relative) == set()  # within the package: never a layer above


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top_level_imports(source: str) -> set[str]:
    """Modules a file imports when it is imported: module-level statements, not under ``if TYPE_CHECKING`` and not
    inside functions (those run later, when every module is loaded)."""
    found = set()
    for node in ast.parse(source).body:
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
    return found


def import_cycles() -> list[list[str]]:
    """Cycles among the project's modules through their module-level imports."""
    modules = {_module_name(path): path for package in FORBIDDEN for path in sorted((ROOT / package).rglob("*.py"))}
    graph = {
        name: sorted(m for m in _top_level_imports(path.read_text()) if m in modules and m != name)
        for name, path in modules.items()
    }
    cycles, state = [], {}

    def visit(name: str, stack: list[str]) -> None:
        state[name] = "open"
        for nxt in graph[name]:
            if state.get(nxt) == "open":
                cycles.append([*stack[stack.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt, [*stack, nxt])
        state[name] = "done"

    for name in graph:
        if name not in state:
            visit(name, [name])
    return cycles


def test_no_module_imports_itself_back() -> None:
    assert import_cycles() == []
