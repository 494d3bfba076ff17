"""Every parameter the code reads by name is one the table defines: a subscript or ``.get`` with a literal that looks
like a parameter name (ArduPilot's style: capitals, digits and underscores, at least one underscore) in the packages
must name a row of :data:`sitl.mavlink.params.DEFINITIONS` (the autopilot's and the simulator's tables), so a
misspelt name (``WPNAV_SPEEED``) fails here, before any flight reads it. MAVLink's own enum tables (``M.enums``) are
the only other such subscripts."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from sitl.mavlink.params import DEFINITIONS

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("autopilot", "sitl", "gcs_scripts", "benchmarks")
NAME = re.compile(r"^[A-Z][A-Z0-9]*(_[A-Z0-9]+)+$")
#: Subscripted containers whose keys look like parameter names but are not parameters.
NOT_PARAMETERS = {"M.enums", "mavlink2.enums", "os.environ", "environ", "env"}  # MAVLink enums, environments


def parameter_reads(root: Path = ROOT) -> dict[str, set[str]]:
    """Each literal parameter-like name read by subscript or ``.get`` under ``root``, with where (file:line)."""
    reads: dict[str, set[str]] = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                key, container = None, None
                if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
                    key, container = node.slice.value, ast.unparse(node.value)
                elif (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "get"
                    and node.args
                    and isinstance(node.args[0], ast.Constant)
                ):
                    key, container = node.args[0].value, ast.unparse(node.func.value)
                if isinstance(key, str) and NAME.match(key) and container not in NOT_PARAMETERS:
                    reads.setdefault(key, set()).add(f"{path.relative_to(root)}:{node.lineno}")
    return reads


def test_every_parameter_read_by_name_is_defined() -> None:
    defined = {d.name for d in DEFINITIONS}
    reads = parameter_reads()
    unknown = {name: sorted(where) for name, where in reads.items() if name not in defined}
    assert not unknown, f"parameters read but not defined: {unknown}"
    assert len(reads) > 90  # the check sees the code's reads (97 names when it was written)


def test_a_misspelt_parameter_is_seen(tmp_path: Path) -> None:
    package = tmp_path / "sitl"
    package.mkdir()
    (package / "bad.py").write_text('def f(v):\n    return v["WPNAV_SPEEED"] + v.get("RTL_ALT", 0)\n')
    reads = parameter_reads(tmp_path)
    assert set(reads) == {"WPNAV_SPEEED", "RTL_ALT"} and "WPNAV_SPEEED" not in {d.name for d in DEFINITIONS}
