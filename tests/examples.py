"""Hypothesis profiles, chosen by the environment variable ``HYPOTHESIS_PROFILE``: ``ci`` (the default, and what
``.ci/run`` runs) with each test's full example count, ``dev`` with a tenth of it for a quick loop. A test that sets
its own count writes ``@settings(max_examples=examples(200))``; tests without one take the profile's."""

from __future__ import annotations

import os

from hypothesis import settings

PROFILES = ("ci", "dev")
DEV_FRACTION = 0.1
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
if PROFILE not in PROFILES:
    raise ValueError(f"HYPOTHESIS_PROFILE must be one of {', '.join(PROFILES)}, got {PROFILE!r}")

settings.register_profile("ci", settings())  # hypothesis' defaults: 100 examples where a test does not say
settings.register_profile("dev", settings(max_examples=10))


def examples(ci_count: int) -> int:
    """``ci_count`` examples in the ``ci`` profile, a tenth of them (at least 5) in ``dev``."""
    return ci_count if PROFILE == "ci" else max(5, int(ci_count * DEV_FRACTION))
