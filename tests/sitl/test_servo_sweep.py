"""docs/reproduction.md, "Feed-forward through the servos": the servo-lag sweep of `tiltrotor-sim servo-sweep`,
flown again and pinned (28 flights in the ideal world but for the servo, a few seconds)."""

from __future__ import annotations

import pytest

from sitl.offline.servo_sweep import servo_sweep, sweep_markdown

PINNED = {  # lag [ms]: (conventional [mm], modified / conventional with preview, causal, servo)
    10.0: (30.0, 0.053, 0.482, 0.025),
    20.0: (29.7, 0.094, 0.366, 0.025),
    35.0: (29.1, 0.168, 0.189, 0.025),
    50.0: (28.2, 0.251, 0.159, 0.026),
    75.0: (26.3, 0.401, 0.188, 0.027),
    100.0: (24.2, 0.565, 0.322, 0.028),
    150.0: (19.8, 0.938, 0.684, 0.031),
}


def test_the_servo_sweep_gives_the_reproduction_table() -> None:
    rows = servo_sweep()
    assert [row.lag_ms for row in rows] == list(PINNED)
    for row in rows:
        conventional, *ratios = PINNED[row.lag_ms]
        assert 1000 * row.conventional_m == pytest.approx(conventional, abs=0.05)
        got = [row.ratio(ff) for ff in ("preview", "causal", "servo")]
        assert got == pytest.approx(ratios, abs=5e-4), (row.lag_ms, got)
    assert all(min(("preview", "causal", "servo"), key=row.ratio) == "servo" for row in rows)
    assert "| 50 | 28.2 |" in sweep_markdown(rows)


def test_a_bad_lag_is_refused() -> None:
    with pytest.raises(ValueError, match="servo lags must be > 0 ms"):
        servo_sweep((10.0, 0.0))
