"""The flight stack as pure computation: parameters, frames, tilt schedules, airframe effectiveness.

Importing this package points numba's on-disk cache at a directory named after a digest of the project's sources.
Numba checks only the timestamp of the file that holds a cached function, not of the files its callees live in, so
after an edit or an upgrade a cached caller could keep a stale copy of a changed callee; a fresh directory per source
digest rules that out. Set ``NUMBA_CACHE_DIR`` to choose the location yourself.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def _configure_numba_cache() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha1()
    for package in ("autopilot", "sitl", "gcs_scripts"):
        for source in sorted((root / package).rglob("*.py")):
            digest.update(source.relative_to(root).as_posix().encode())
            digest.update(source.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "tiltrotor-flight-stack"
    # numba's config attributes are set at import, so its stubs do not know them
    numba.config.CACHE_DIR = str(base / f"numba-{digest.hexdigest()[:16]}")  # type: ignore[attr-defined]


_configure_numba_cache()
