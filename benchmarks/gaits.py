"""Singularity analysis throughput: ``tiltrotor-gaits analyze`` of the whole catalog at scales 1, 2, 3.

Prints, in one run:
- the in-process time of the analysis (1000 tilt samples per cycle, 0.25° attitude grid), warm compile cache;
- the same analysis done the direct way (θ* evaluated for every curve and φ, K × m arctangents, then reduced),
  as a baseline, and the speed-up;
- the wall time of the whole command (``tiltrotor-gaits analyze --scale 1,2,3 --json``, a new process), cold
  (empty numba cache) and warm.

- the whole-catalog trade-off (``tiltrotor-gaits tradeoff --json``: every gait at s = 0.05, …, 1), in process and as
  a command;
- one design run (``tiltrotor-gaits design --from walk --constraint margin_deg>=80 --seed 1``), and the same with
  ``--bias`` (15 variables instead of 11).

The last lines are ``gaits_analyze_wall_s S``: the warm wall time of the whole command (target ≤ 2 s), and
``gaits_tradeoff_wall_s S``: the trade-off command's (target ≤ 5 s), ``gaits_design_wall_s S`` and
``gaits_design_bias_wall_s S``: one design run (target ≤ 60 s).

    python benchmarks/gaits.py
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from autopilot.gaits import catalog_names, load_gait
from autopilot.singularity import analyze_gait, det_coefficients
from autopilot.tradeoff import DEFAULT_SCALES, tradeoff

SCALES = (1, 2, 3)
SAMPLES = 1000
RESOLUTION_DEG = 0.25


def _direct_analysis(tilt: np.ndarray) -> tuple[float, float]:
    """Baseline: every curve θ*_k(φ) on the grid, then margin and area from the full (K, m) array."""
    coeff = det_coefficients(tilt)
    np.seterr(divide="ignore")  # an instant with A = 0 gives θ* = ±90°, which the reductions below handle
    roll_deg = np.linspace(-90.0, 90.0, int(round(180.0 / RESOLUTION_DEG)) + 1)
    roll = np.radians(roll_deg)
    pitch = np.degrees(
        np.arctan(
            -(np.sin(roll)[None, :] * coeff.b[:, None] + np.cos(roll)[None, :] * coeff.c[:, None]) / coeff.a[:, None]
        )
    )
    margin = float(np.min(np.hypot(roll_deg[None, :], pitch)))
    above = (-coeff.c / coeff.a) > 0.0
    upper = np.min(np.where(above[:, None], pitch, 90.0), axis=0)
    lower = np.max(np.where(~above[:, None], pitch, -90.0), axis=0)
    area = float(np.trapezoid(np.clip(upper - lower, 0.0, None), roll_deg))
    return margin, area


def _time(function, repeats: int = 5) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        function()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def main() -> None:
    gaits = [load_gait(name) for name in catalog_names()]
    cases = [g.with_scale(n) for g in gaits for n in SCALES]
    analyze_gait(cases[0], SAMPLES, RESOLUTION_DEG)  # compile / load the cache

    fast_s = _time(lambda: [analyze_gait(case, SAMPLES, RESOLUTION_DEG) for case in cases])
    regular = [case for case in cases if not analyze_gait(case, SAMPLES, RESOLUTION_DEG).singular_at_level]
    tilts = [case.cycle(SAMPLES).tilt_rad for case in regular]
    direct_s = _time(lambda: [_direct_analysis(t) for t in tilts])
    fast_regular_s = _time(lambda: [analyze_gait(case, SAMPLES, RESOLUTION_DEG) for case in regular])
    # The two agree (the baseline ignores vertical lines, which the catalog does not produce).
    for case, tilt in zip(regular, tilts):
        result = analyze_gait(case, SAMPLES, RESOLUTION_DEG)
        margin, area = _direct_analysis(tilt)
        assert abs(margin - result.margin_deg) < 1e-6 and abs(area - result.accepted_area_deg2) < 1e-3 * area
    print(
        f"analysis of {len(gaits)} gaits x scales {SCALES} ({SAMPLES} samples, {RESOLUTION_DEG} deg): "
        f"{fast_s * 1e3:.1f} ms in process"
    )
    print(
        f"the {len(regular)} non-singular cases: {fast_regular_s * 1e3:.1f} ms "
        "(whole analysis: gait sampling, envelope, hover trim) vs "
        f"{direct_s * 1e3:.1f} ms (baseline: only the curves, every θ*_k(φ) evaluated): "
        f"{direct_s / fast_regular_s:.1f}x"
    )

    command = [sys.executable, "-m", "sitl.offline.gaits_cli", "analyze", "--scale", "1,2,3", "--json"]
    with tempfile.TemporaryDirectory() as cache_dir:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
        t0 = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, env=env)
        cold_s = time.perf_counter() - t0
    warm = []
    for _ in range(5):
        t0 = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        warm.append(time.perf_counter() - t0)
    warm_s = statistics.median(warm)
    print(
        f"whole command `tiltrotor-gaits analyze --scale 1,2,3 --json`: cold {cold_s:.2f} s (empty cache), "
        f"warm {warm_s:.2f} s (median of 5, includes Python start-up and imports)"
    )
    tradeoff_command = [sys.executable, "-m", "sitl.offline.gaits_cli", "tradeoff", "--json"]
    tradeoff_runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run(tradeoff_command, check=True, capture_output=True)
        tradeoff_runs.append(time.perf_counter() - t0)
    tradeoff_s = statistics.median(tradeoff_runs)
    in_process_s = _time(lambda: [tradeoff(g) for g in gaits], repeats=3)
    print(
        f"whole-catalog trade-off `tiltrotor-gaits tradeoff --json` ({len(gaits)} gaits x {len(DEFAULT_SCALES)} "
        f"scales): {in_process_s:.2f} s in process, {tradeoff_s:.2f} s the whole command (median of 3)"
    )
    design_s = {}
    for label, extra in (("", []), (" --bias", ["--bias"])):
        with tempfile.TemporaryDirectory() as folder:
            design_command = [
                sys.executable,
                "-m",
                "sitl.offline.gaits_cli",
                "design",
                "--from",
                "walk",
                "--constraint",
                "margin_deg>=80",
                "--seed",
                "1",
                *extra,
                "--out",
                os.path.join(folder, "designed.toml"),
                "--json",
            ]
            t0 = time.perf_counter()
            run = subprocess.run(design_command, check=True, capture_output=True, text=True)
            design_s[label] = time.perf_counter() - t0
        print(
            f"one design run (`tiltrotor-gaits design --from walk --constraint margin_deg>=80 --seed 1{label}`, 60 "
            f"generations): {design_s[label]:.1f} s; {run.stdout.strip()}"
        )
    print(f"gaits_analyze_wall_s {warm_s:.3f}")
    print(f"gaits_tradeoff_wall_s {tradeoff_s:.3f}")
    print(f"gaits_design_wall_s {design_s['']:.3f}")
    print(f"gaits_design_bias_wall_s {design_s[' --bias']:.3f}")


if __name__ == "__main__":
    main()
