"""``tiltrotor-gaits``: the gait catalog and its singularity analysis.

Gaits are named from the catalog, given as ``fixed:A1,A2,A3,A4`` (constant tilt in degrees), or as a path to a
``.toml`` gait file. Directories of extra gait files come from ``--gait-dir`` and ``$TILTROTOR_GAIT_PATH``
(colon-separated).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from autopilot.gait_design import CONSTRAINTS, OBJECTIVES, DesignSpec, gait_toml
from autopilot.gaits import Gait, GaitError, catalog_names, load_gait
from autopilot.singularity import analyze_gait, min_scale
from autopilot.tradeoff import DEFAULT_SCALES, pareto_front, tradeoff
from sitl.argtypes import positive_float, positive_int


def _scale_list(text: str) -> list[int]:
    try:
        scales = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected integers ≥ 1 separated by commas, got {text!r}") from None
    if not scales or any(n < 1 for n in scales):
        raise argparse.ArgumentTypeError(f"expected integers ≥ 1 separated by commas, got {text!r}")
    return scales


def _fraction_list(text: str) -> list[float]:
    try:
        scales = [float(part) for part in text.split(",")]
    except ValueError:
        scales = []
    if not scales or not all(math.isfinite(s) and 0.0 < s <= 1.0 for s in scales):
        raise argparse.ArgumentTypeError(f"expected scales in (0, 1] separated by commas, got {text!r}")
    return scales


def _constraint(text: str) -> tuple[str, str, float]:
    op = ">=" if ">=" in text else "<="
    name, sep, value = text.partition(op)
    try:
        bound = float(value)
    except ValueError:
        bound = math.nan
    if not sep or name.strip() not in CONSTRAINTS or not math.isfinite(bound):
        raise argparse.ArgumentTypeError(
            f"expected NAME>=VALUE or NAME<=VALUE with NAME one of {', '.join(CONSTRAINTS)}, got {text!r}"
        )
    return name.strip(), op, bound


def _amplitude(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of degrees, got {text!r}") from None
    if not (math.isfinite(value) and 0.0 <= value < 90.0):
        raise argparse.ArgumentTypeError(f"expected an amplitude in [0, 90) degrees, got {text!r}")
    return value


def _shape_options(command: argparse.ArgumentParser) -> None:
    """--amplitude and --period, shared by the commands that show or draw one gait's cycle."""
    command.add_argument("--amplitude", type=_amplitude, metavar="DEG", help="override every rotor's amplitude [deg]")
    command.add_argument("--period", type=positive_float, help="period T [s] (default: the gait's)")


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tiltrotor-gaits", description=__doc__.split("\n")[0])
    parser.add_argument(
        "--gait-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="directory of extra NAME.toml gait files (repeatable)",
    )
    commands = parser.add_subparsers(dest="command", required=True)

    commands.add_parser("list", help="the gaits of the catalog")

    show = commands.add_parser("show", help="the tilt angles over one cycle")
    show.add_argument("gait")
    _shape_options(show)
    show.add_argument("--scale", type=positive_int, help="scale n, α ← α/n (default: the gait's)")
    show.add_argument("--samples", type=positive_int, default=20, help="rows over the cycle (default 20)")
    show.add_argument("--json", action="store_true")

    analyze = commands.add_parser("analyze", help="singular attitudes of each gait")
    analyze.add_argument("gaits", nargs="*", metavar="GAIT", help="gaits to analyse (default: the whole catalog)")
    analyze.add_argument("--scale", type=_scale_list, help="scale n, or several as 1,2,3 (default: the gait's)")
    analyze.add_argument("--amplitude", type=_amplitude, metavar="DEG", help="override every rotor's amplitude [deg]")
    analyze.add_argument(
        "--margin",
        type=positive_float,
        metavar="D",
        help="also find the smallest scale with a margin of at least D degrees",
    )
    analyze.add_argument("--samples", type=positive_int, default=1000, help="tilt samples per cycle (default 1000)")
    analyze.add_argument("--resolution", type=positive_float, default=0.25, help="attitude grid [deg] (default 0.25)")
    analyze.add_argument("--json", action="store_true")

    plot = commands.add_parser("plot", help="singular curves at several scales in one figure (seed Figs. 9–11)")
    plot.add_argument("gait")
    plot.add_argument("--scales", type=_scale_list, default=[1, 2, 3], help="scales to draw (default 1,2,3)")
    _shape_options(plot)
    plot.add_argument("--samples", type=positive_int, default=200, help="curves drawn per cycle (default 200)")
    plot.add_argument("--out", required=True, type=Path, help="output image (.png)")

    trade = commands.add_parser(
        "tradeoff",
        help="singularity margin against lateral-force capacity along a "
        "continuous scale s, and the Pareto front (docs/gaits.md)",
    )
    trade.add_argument("gaits", nargs="*", metavar="GAIT", help="gaits (default: the whole catalog)")
    trade.add_argument(
        "--scales",
        type=_fraction_list,
        default=list(DEFAULT_SCALES),
        help="scales s in (0, 1], α ← s·α (default 0.05,0.10,…,1)",
    )
    trade.add_argument("--samples", type=positive_int, default=500, help="tilt samples per cycle (default 500)")
    trade.add_argument("--resolution", type=positive_float, default=0.25, help="attitude grid [deg] (default 0.25)")
    trade.add_argument("--json", action="store_true", help="one row per gait and scale")
    trade.add_argument("--plot", type=Path, metavar="FILE", help="draw the trade-off (.png)")

    design = commands.add_parser(
        "design",
        help="optimise a gait's shape for lateral force or margin under the "
        "vehicle's constraints; writes a gait file (docs/gaits.md)",
    )
    design.add_argument("--from", dest="base", default="walk", metavar="GAIT", help="starting gait (default walk)")
    design.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default="capacity",
        help="maximise capacity (lateral force at the hover trim) or margin (default capacity)",
    )
    design.add_argument(
        "--constraint",
        action="append",
        default=[],
        type=_constraint,
        metavar="NAME>=VALUE",
        help=f"a floor (NAME>=VALUE) or a ceiling (NAME<=VALUE), repeatable; NAME one of {', '.join(CONSTRAINTS)}",
    )
    design.add_argument(
        "--world",
        default="realistic",
        help="world profile whose servo travel and rate bound the tilts (default realistic)",
    )
    design.add_argument(
        "--period", type=positive_float, help="period T [s] the servo rate is checked at (default: the gait's)"
    )
    design.add_argument(
        "--waveform",
        default="",
        metavar="NAME|all",
        help="also choose the waveform: one of retract_linear, cosine, sine, or all (one search each, "
        "the best kept; default: the starting gait's)",
    )
    design.add_argument(
        "--bias", action="store_true", help="also choose each rotor's constant tilt bias (default: the starting gait's)"
    )
    design.add_argument(
        "--flight-tolerance",
        type=positive_float,
        default=0.05,
        metavar="M",
        help="the check flight (circle, ideal world, 30 s) must keep its sup error within M metres, with no rotor "
        "at a speed limit (default 0.05)",
    )
    design.add_argument("--seed", type=int, default=0, help="optimiser seed (default 0): the same seed, the same file")
    design.add_argument("--maxiter", type=positive_int, default=60, help="generations (default 60)")
    design.add_argument("--out", type=Path, required=True, help="the designed gait file (.toml)")
    design.add_argument("--json", action="store_true", help="print the result as JSON")

    sensitivity = commands.add_parser(
        "sensitivity",
        help="which reconstructions of the seed's gaits (mapping, signs, "
        "duty factor, waveform, amplitude) give its classification",
    )
    sensitivity.add_argument("--json", action="store_true")

    plot_gait = commands.add_parser("plot-gait", help="α₁..α₄ over one period (seed Figs. 2–8)")
    plot_gait.add_argument("gait")
    _shape_options(plot_gait)
    plot_gait.add_argument("--scale", type=positive_int, help="scale n (default: the gait's)")
    plot_gait.add_argument("--out", required=True, type=Path, help="output image (.png)")
    return parser


def _gait_dirs(args: argparse.Namespace) -> list[str]:
    from_env = [d for d in os.environ.get("TILTROTOR_GAIT_PATH", "").split(os.pathsep) if d]
    return [*args.gait_dir, *from_env]


def _load(spec: str, args: argparse.Namespace) -> Gait:
    gait = load_gait(spec, _gait_dirs(args))
    if getattr(args, "amplitude", None) is not None:
        gait = gait.with_amplitude(args.amplitude)
    if getattr(args, "period", None) is not None:
        gait = gait.with_period(args.period)
    if getattr(args, "scale", None) is not None and isinstance(args.scale, int):
        gait = gait.with_scale(args.scale)
    return gait


def _list(args: argparse.Namespace) -> int:
    for name in catalog_names(_gait_dirs(args)):
        gait = load_gait(name, _gait_dirs(args))
        print(f"{name:<18} {gait.description}")
    print(f"{'fixed:A1,A2,A3,A4':<18} constant tilt, angles in degrees (fixed:0,0,0,0 is an ordinary quadrotor)")
    return 0


def _show(args: argparse.Namespace) -> int:
    gait = _load(args.gait, args)
    series = gait.cycle(args.samples)
    if args.json:
        print(
            json.dumps(
                {
                    "gait": gait.name,
                    "period_s": gait.period_s,
                    "scale": gait.scale,
                    "time_s": series.time_s.tolist(),
                    "tilt_deg": np.degrees(series.tilt_rad).tolist(),
                    "tilt_rate_deg_s": np.degrees(series.tilt_rate_rad_s).tolist(),
                }
            )
        )
        return 0
    print(f"{gait.label}: {gait.description}")
    print(f"{'t [s]':>8} " + " ".join(f"{f'α{i + 1} [deg]':>10}" for i in range(4)))
    for t, row in zip(series.time_s, np.degrees(series.tilt_rad)):
        print(f"{t:8.4f} " + " ".join(f"{v:10.3f}" for v in row))
    return 0


def _analyze(args: argparse.Namespace) -> int:
    names = args.gaits or catalog_names(_gait_dirs(args))
    report: dict[str, dict[str, object]] = {}
    for spec in names:
        gait = _load(spec, args)
        scales = args.scale or [gait.scale]
        per_scale = {}
        for n in scales:
            result = analyze_gait(gait.with_scale(n), args.samples, args.resolution)
            per_scale[str(n)] = {
                "scale": n,
                "singular_at_level": result.singular_at_level,
                "margin_deg": round(result.margin_deg, 4),
                "accepted_area_deg2": round(result.accepted_area_deg2, 2),
                "hover_feasible": result.hover_feasible,
                "level_det_range": [round(result.level_det_min, 6), round(result.level_det_max, 6)],
            }
        entry: dict[str, object] = dict(per_scale[str(scales[0])])
        entry["period_s"] = gait.period_s
        entry["min_scale"] = min_scale(gait, None, args.samples, args.resolution)
        entry["min_scale_hover_feasible"] = min_scale(gait, None, args.samples, args.resolution, hover_trim=True)
        if args.margin is not None:
            entry["margin_required_deg"] = args.margin
            entry["min_scale_for_margin"] = min_scale(gait, args.margin, args.samples, args.resolution)
        entry["scales"] = per_scale
        report[gait.name] = entry
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    header = (
        f"{'gait':<18} {'n':>3} {'singular@level':>14} {'margin°':>8} {'area deg²':>10} {'hover':>6} "
        f"{'min n':>5} {'n(hover)':>8}"
    )
    if args.margin is not None:
        header += f" {f'n(≥{args.margin:g}°)':>9}"
    print(header)
    for name, entry in report.items():
        for n_text, result in entry["scales"].items():  # type: ignore[union-attr]
            line = (
                f"{name:<18} {n_text:>3} {result['singular_at_level']!s:>14} {result['margin_deg']:>8.2f} "
                f"{result['accepted_area_deg2']:>10,.0f} {result['hover_feasible']!s:>6} "
                f"{entry['min_scale']!s:>5} {entry['min_scale_hover_feasible']!s:>8}"
            )
            if args.margin is not None:
                line += f" {entry['min_scale_for_margin']!s:>9}"
            print(line)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from sitl.offline.analysis_figures import plot_singular_curves

    path = plot_singular_curves(_load(args.gait, args), args.scales, args.out, samples=args.samples)
    print(f"wrote {path}")
    return 0


def _tradeoff(args: argparse.Namespace) -> int:
    points = [
        p
        for spec in (args.gaits or catalog_names(_gait_dirs(args)))
        for p in tradeoff(_load(spec, args), args.scales, args.samples, args.resolution)
    ]
    front = pareto_front(points)
    on_front = {(p.gait, p.scale) for p in front}

    def finite(value: float) -> float | None:
        return value if math.isfinite(value) else None

    rows = [
        {
            "gait": p.gait,
            "scale": p.scale,
            "margin_deg": round(p.margin_deg, 4),
            "accepted_area_deg2": round(p.accepted_area_deg2, 2),
            "singular_at_level": p.singular_at_level,
            "hover_feasible": p.hover_feasible,
            "lateral_capacity_n": finite(p.lateral_capacity_n),
            "lateral_worst_n": finite(p.lateral_worst_n),
            "lateral_peak_n": finite(p.lateral_peak_n),
            "lateral_net_n": finite(p.lateral_net_n),
            "pareto": (p.gait, p.scale) in on_front,
        }
        for p in points
    ]
    if args.plot is not None:
        from sitl.offline.analysis_figures import plot_tradeoff

        plot_tradeoff(points, front, args.plot)
    if args.json:
        print(json.dumps(rows))
        return 0
    print(
        f"{'gait':<18} {'s':>5} {'margin°':>8} {'area deg²':>10} {'hover':>6} {'F_lat mean N':>12} "
        f"{'worst N':>8} {'peak N':>8} {'net N':>8} {'Pareto':>6}"
    )
    for row in rows:
        capacity, worst, peak, net = (
            "–" if row[k] is None else f"{row[k]:.4f}"
            for k in ("lateral_capacity_n", "lateral_worst_n", "lateral_peak_n", "lateral_net_n")
        )
        print(
            f"{row['gait']:<18} {row['scale']:>5.2f} {row['margin_deg']:>8.2f} {row['accepted_area_deg2']:>10,.0f} "
            f"{row['hover_feasible']!s:>6} {capacity:>12} {worst:>8} {peak:>8} {net:>8} "
            f"{'*' if row['pareto'] else '':>6}"
        )
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0


def _design(args: argparse.Namespace) -> int:
    from sitl.offline.design_flight import FLIGHT_DURATION_S, FLIGHT_REFERENCE, design_that_flies
    from sitl.version import package_version
    from sitl.world import load_world

    if args.out.suffix != ".toml":
        raise GaitError(f"--out must name a .toml gait file, got {str(args.out)!r}")
    servo = load_world(args.world).servo
    base = _load(args.base, args)
    spec = DesignSpec(
        args.objective,
        tuple(args.constraint),
        servo.min_rad,
        servo.max_rad,
        servo.rate_limit_rad_s,
        vary_bias=args.bias,
        seed=args.seed,
        maxiter=args.maxiter,
    )
    waveforms = (
        ("retract_linear", "cosine", "sine") if args.waveform == "all" else ((args.waveform,) if args.waveform else ())
    )
    flown = design_that_flies(base, spec, args.out.stem, waveforms=waveforms, tolerance_m=args.flight_tolerance)
    result = flown.result
    floor = [] if flown.margin_floor_deg is None else [f"margin_deg >= {flown.margin_floor_deg:g} (to fly)"]
    provenance = {
        "designed_from": base.name,
        "objective": args.objective,
        "constraints": [
            "regular at level",
            "hover trim with the rotors' signs",
            f"trim rotor speeds within the speed limits less {spec.rotor_headroom:.0%} of the hover speed",
            f"servo travel {servo.min_rad:.4f} … {servo.max_rad:.4f} rad",
            f"servo rate {servo.rate_limit_rad_s:g} rad/s at T = {base.period_s:g} s (world {args.world})",
            f"steady push <= {spec.max_push_n:.4f} N",
            *(f"{n} {op} {v:g}" for n, op, v in args.constraint),
            *floor,
        ],
        "flight_check": f"{FLIGHT_REFERENCE}, ideal world, modified decoupler, exact law, {FLIGHT_DURATION_S:g} s, "
        f"within {args.flight_tolerance:g} m and no rotor at a speed limit",
        "flight_sup_error_m": flown.flight.sup_error_m,
        "flight_saturated_ticks": flown.flight.saturated_ticks,
        "designs_flown": len(flown.attempts),
        "waveforms_searched": list(waveforms) or [r.waveform for r in base.rotors[:1]],
        "bias_varied": args.bias,
        "seed": args.seed,
        "maxiter": args.maxiter,
        "popsize": spec.popsize,
        "optimiser": "scipy differential_evolution",
        "score_lateral_capacity_n": result.score.lateral_capacity_n,
        "score_margin_deg": result.score.margin_deg,
        "score_accepted_area_deg2": result.score.accepted_area_deg2,
        "evaluations": result.evaluations,
        "version": package_version(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(gait_toml(result.gait, provenance), encoding="utf-8")
    summary = {
        "out": str(args.out),
        "objective": args.objective,
        "objective_value": result.objective_value,
        **dataclasses.asdict(result.score),
        "evaluations": result.evaluations,
        "wall_s": result.wall_s,
        "flight_sup_error_m": flown.flight.sup_error_m,
        "flight_saturated_ticks": flown.flight.saturated_ticks,
        "margin_floor_deg": flown.margin_floor_deg,
        "designs_flown": len(flown.attempts),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"designed {args.out} from {base.name}: {args.objective} {result.objective_value:.4g} "
            f"(lateral capacity {result.score.lateral_capacity_n:.4f} N, margin {result.score.margin_deg:.2f} deg, "
            f"area {result.score.accepted_area_deg2:,.0f} deg²), {result.evaluations} evaluations in "
            f"{result.wall_s:.1f} s; flies the {FLIGHT_REFERENCE} at {flown.flight.sup_error_m:.3g} m sup error "
            f"(design {len(flown.attempts)} flown"
            + ("" if flown.margin_floor_deg is None else f", margin floor {flown.margin_floor_deg:g} deg")
            + ")"
        )
    return 0


def _sensitivity(args: argparse.Namespace) -> int:
    from sitl.offline.reconstruction import sweep

    result = sweep()
    if args.json:
        print(
            json.dumps(
                {
                    "total": result.total,
                    "reproducing": result.reproducing,
                    "run_unscaled": result.run_unscaled,
                    "by_choice": result.by_choice,
                    "ours_reproduces": result.ours.reproduces,
                    "ours_run_unscaled": result.ours.run_flies_unscaled,
                    "run_unscaled_variants": [dataclasses.asdict(v) for v in result.flying],
                }
            )
        )
        return 0
    print(
        f"{result.reproducing} of {result.total} reconstructions give the seed's classification; "
        f"{result.run_unscaled} of them also fly the run unscaled (hover trim at scale 1)"
    )
    print(
        f"ours (mapping LF,LH,RH,RF, signs +,+,-,-, 30 deg, retract_linear): reproduces "
        f"{result.ours.reproduces}, run unscaled {result.ours.run_flies_unscaled}"
    )
    for choice in ("duty_shift", "waveform", "amplitude_deg"):
        cells = ", ".join(f"{value}: {hits}/{n}" for value, (n, hits) in result.by_choice[choice].items())
        print(f"  {choice}: {cells}")
    for choice in ("mapping", "signs"):
        good = sum(1 for n, hits in result.by_choice[choice].values() if hits)
        print(f"  {choice}: {good} of {len(result.by_choice[choice])} values reproduce in some variant")
    return 0


def _plot_gait(args: argparse.Namespace) -> int:
    from sitl.offline.analysis_figures import plot_gait

    path = plot_gait(_load(args.gait, args), args.out)
    print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tiltrotor-gaits``; returns the exit code (2 on a bad gait or flag, with a one-line reason)."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    handlers = {
        "list": _list,
        "show": _show,
        "analyze": _analyze,
        "plot": _plot,
        "plot-gait": _plot_gait,
        "tradeoff": _tradeoff,
        "design": _design,
        "sensitivity": _sensitivity,
    }
    try:
        return handlers[args.command](args)
    except (GaitError, ValueError) as error:
        print(f"tiltrotor-gaits: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
