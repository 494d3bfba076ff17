"""Figures of the paper's analysis, drawn with matplotlib (Agg, no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection

from autopilot.gaits import Gait
from autopilot.singularity import analyze_gait, curve_envelope, singular_curves

#: Colours of scales 1, 2, 3 in the seed's Figs. 9–11 (blue, green, brown); further scales cycle through the rest.
SCALE_COLOURS = ("tab:blue", "tab:green", "tab:brown", "tab:purple", "tab:orange", "tab:gray")


def plot_singular_curves(
    gait: Gait, scales: Sequence[int], out: Path | str, samples: int = 200, resolution_deg: float = 0.25
) -> Path:
    """The attitudes (φ, θ) [deg] where the decoupling matrix is singular during one cycle, one colour per scale,
    with the accepted region around (0, 0) outlined (like the seed's Figs. 9–11). Returns the written path."""
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    handles = []
    for index, n in enumerate(scales):
        scaled = gait.with_scale(n)
        colour = SCALE_COLOURS[index % len(SCALE_COLOURS)]
        tilt = scaled.cycle(samples).tilt_rad
        curves = singular_curves(tilt, resolution_deg)
        segments = [np.column_stack([curves.roll_deg, row]) for row in curves.pitch_deg if not np.isnan(row[0])]
        segments += [np.array([[x, -90.0], [x, 90.0]]) for x in curves.vertical_roll_deg if not np.isnan(x)]
        ax.add_collection(LineCollection(segments, colors=colour, linewidths=0.6, alpha=0.35))
        result = analyze_gait(scaled, samples=max(samples, 1000), resolution_deg=resolution_deg)
        if not result.singular_at_level:
            envelope = curve_envelope(scaled.cycle(max(samples, 1000)).tilt_rad, resolution_deg)
            inside = (
                (envelope.upper_deg > envelope.lower_deg)
                & (envelope.roll_deg > envelope.left_deg)
                & (envelope.roll_deg < envelope.right_deg)
            )
            ax.fill_between(
                envelope.roll_deg,
                envelope.lower_deg,
                envelope.upper_deg,
                where=inside,
                color=colour,
                alpha=0.08,
                linewidth=0,
            )
        label = (
            f"scale 1/{n}: singular at level"
            if result.singular_at_level
            else f"scale 1/{n}: margin {result.margin_deg:.1f}°, accepted {result.accepted_area_deg2:,.0f} deg²"
        )
        handles.append(plt.Line2D([], [], color=colour, label=label))
    ax.plot([0.0], [0.0], "k+", markersize=10)
    ax.set_xlim(-90.0, 90.0)
    ax.set_ylim(-90.0, 90.0)
    ax.set_aspect("equal")
    ax.set_xlabel("roll φ [deg]")
    ax.set_ylabel("pitch θ [deg]")
    ax.set_title(f"Singular attitudes over one cycle: {gait.name} (T = {gait.period_s:g} s)")
    ax.legend(handles=handles, loc="lower left", fontsize=8, framealpha=0.9)
    ax.grid(True, linewidth=0.3)
    return _save(fig, out)


def plot_gait(gait: Gait, out: Path | str, samples: int = 1000) -> Path:
    """α₁..α₄ [deg] over one period (like the seed's Figs. 2–8). Returns the written path."""
    series = gait.cycle(samples)
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    for i, rotor in enumerate(gait.rotors):
        ax.plot(series.time_s, np.degrees(series.tilt_rad[:, i]), label=f"α{i + 1} ({rotor.leg}, {rotor.sign:+d})")
    ax.set_xlim(0.0, gait.period_s)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tilt angle [deg]")
    ax.set_title(f"{gait.name}: period {gait.period_s:g} s, scale 1/{gait.scale}")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    ax.grid(True, linewidth=0.3)
    return _save(fig, out)


def _save(fig: plt.Figure, out: Path | str, tight: bool = True) -> Path:
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_radar(
    results: Sequence, out: Path | str, title: str, gait_order: Sequence[str], axis_labels: dict[str, str]
) -> Path:
    """Radar charts like the seed's Figs. 12–13: one per gait period, an axis per gait (in ``gait_order``, labelled
    by ``axis_labels``), the conventional decoupler's sup error as the outer (blue) polygon and the modified
    decoupler's as the inner (purple) one.

    ``results``: :class:`sitl.offline.paper.CaseResult` of one reference and one law."""
    periods = sorted({r.case.period_s for r in results})
    gaits = [g for g in gait_order if any(r.case.gait == g for r in results)]
    value = {(r.case.gait, r.case.period_s, r.case.decoupler): r.sup_error_m for r in results}
    angles = np.linspace(0.0, 2.0 * np.pi, len(gaits), endpoint=False)
    closed = np.append(angles, angles[0])
    fig, axes = plt.subplots(1, len(periods), figsize=(4.2 * len(periods), 4.4), subplot_kw={"projection": "polar"})
    axes = np.atleast_1d(axes)
    top = max(value.values()) if value else 1.0
    for ax, period, shade in zip(axes, periods, ("0.85", "#f4c7c3", "#fbe7a1")):
        ax.set_facecolor(shade)
        for decoupler, colour in (("conventional", "tab:blue"), ("modified", "tab:purple")):
            radii = [value.get((g, period, decoupler), np.nan) for g in gaits]
            ax.plot(closed, radii + radii[:1], color=colour, marker="o", label=decoupler)
            ax.fill(closed, radii + radii[:1], color=colour, alpha=0.15)
        ax.set_xticks(angles)
        ax.set_xticklabels([axis_labels[g] for g in gaits])
        ax.set_ylim(0.0, 1.1 * top)
        ax.set_title(f"T = {period:g} s", fontsize=10)
        ax.tick_params(axis="y", labelsize=6)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 0.95))
    return _save(fig, out, tight=False)


def plot_tradeoff(points: Sequence, front: Sequence, out: Path | str) -> Path:
    """The seed's "another interesting story", drawn: per gait, the singularity margin [deg] and the lateral-force
    capacity [N] along the continuous scale s (left), and capacity against margin with the Pareto front across the
    gaits (right). ``points``/``front``: :class:`autopilot.tradeoff.TradeoffPoint`."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(11.5, 4.6))
    twin = left.twinx()
    gaits = list(dict.fromkeys(p.gait for p in points))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, gait in enumerate(gaits):
        colour = colours[index % len(colours)]
        mine = [p for p in points if p.gait == gait]
        scales = [p.scale for p in mine]
        left.plot(scales, [p.margin_deg for p in mine], color=colour, label=gait)
        twin.plot(scales, [p.lateral_capacity_n for p in mine], color=colour, linestyle="--")
        usable = [p for p in mine if p.hover_feasible and not p.singular_at_level]
        right.plot(
            [p.margin_deg for p in usable], [p.lateral_capacity_n for p in usable], marker=".", color=colour, label=gait
        )
    right.plot(
        [p.margin_deg for p in front],
        [p.lateral_capacity_n for p in front],
        color="black",
        linewidth=2.5,
        alpha=0.35,
        label="Pareto front",
    )
    left.set_xlabel("scale s (α ← s·α)")
    left.set_ylabel("singularity margin [deg] (solid)")
    twin.set_ylabel("lateral capacity at the hover trim [N] (dashed)")
    left.legend(fontsize=7, loc="lower left")
    right.set_xlabel("singularity margin [deg]")
    right.set_ylabel("lateral capacity [N] (mean |F_lat| over the cycle)")
    right.set_title("regular at level with a hover trim", fontsize=9)
    right.legend(fontsize=7)
    fig.suptitle("scaling: attitude margin against lateral force")
    fig.tight_layout()
    return _save(fig, out, tight=False)
