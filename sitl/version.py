"""The installed version of the flight stack, as stored in campaign rows and gait-design results."""

from __future__ import annotations

from importlib import metadata

DISTRIBUTION = "tiltrotor-flight-stack"


def package_version() -> str:
    """The installed version of the flight stack (``unknown`` when run from a tree that is not installed)."""
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "unknown"
