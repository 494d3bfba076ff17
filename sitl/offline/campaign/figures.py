"""Figures of a campaign report (matplotlib, Agg): error distributions per gait and period, error against the wind
speed and against each drawn model error. Sup errors are drawn on a log axis, clipped at the divergence threshold."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sitl.offline.campaign.spec import VARIABLES, gait_label
from sitl.offline.claims import DIVERGED_M

DECOUPLER_COLOURS = {"conventional": "tab:red", "modified": "tab:blue"}
_CELLS_PER_ROW = 15  # a figure a page can hold; more cells wrap onto further rows
_MODEL_ERRORS = tuple(v for v in VARIABLES if v.startswith(("mismatch_", "cog_offset_")))


def _errors(rows: list[dict]) -> np.ndarray:
    values = np.array([r["sup_error_m"] for r in rows], dtype=float)
    return np.clip(np.where(np.isfinite(values), values, DIVERGED_M), 1e-4, DIVERGED_M)


def _colour(decoupler: str) -> str:
    return DECOUPLER_COLOURS.get(decoupler, "tab:gray")


def plot_error_distributions(rows: list[dict], out: Path) -> Path:
    """Box plots of the sup error [m] per (gait, period), one box per decoupler; rows of at most
    ``_CELLS_PER_ROW`` cells."""
    cells = list(dict.fromkeys((r["gait"], r["period_s"]) for r in sorted(rows, key=lambda r: r["cell"])))
    decouplers = sorted({r["decoupler"] for r in rows})
    lines = [cells[k : k + _CELLS_PER_ROW] for k in range(0, len(cells), _CELLS_PER_ROW)]
    fig, axes = plt.subplots(
        len(lines), 1, squeeze=False, figsize=(max(6.0, 0.9 * len(lines[0]) * len(decouplers)), 1.0 + 3.2 * len(lines))
    )
    width = 0.8 / len(decouplers)
    for ax, line in zip(axes[:, 0], lines):
        for j, decoupler in enumerate(decouplers):
            data = [
                _errors([r for r in rows if (r["gait"], r["period_s"]) == cell and r["decoupler"] == decoupler])
                for cell in line
            ]
            data = [d if d.size else np.array([np.nan]) for d in data]
            positions = np.arange(len(line)) + (j - (len(decouplers) - 1) / 2) * width
            boxes = ax.boxplot(
                data,
                positions=positions,
                widths=width * 0.9,
                patch_artist=True,
                showfliers=True,
                flierprops={"markersize": 2},
            )
            for patch in boxes["boxes"]:
                patch.set_facecolor(_colour(decoupler))
                patch.set_alpha(0.5)
            ax.plot([], [], color=_colour(decoupler), linewidth=6, alpha=0.5, label=decoupler)
        ax.set_xticks(np.arange(len(line)), [f"{gait_label(g)}\nT={t:g}" for g, t in line], fontsize=7)
        ax.set_xlim(-0.5, len(lines[0]) - 0.5)
        ax.set_yscale("log")
        ax.set_ylabel("sup error [m]")
    axes[0, 0].set_title("sup error over the draws, per gait and period")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_error_against(rows: list[dict], variables: list[str], out: Path, title: str) -> Path:
    """Sup error [m] against each of ``variables`` (one panel each), coloured by decoupler."""
    columns = min(3, len(variables))
    lines = (len(variables) + columns - 1) // columns
    fig, axes = plt.subplots(lines, columns, figsize=(4.2 * columns, 3.3 * lines), squeeze=False)
    for ax, variable in zip(axes.flat, variables):
        for decoupler in sorted({r["decoupler"] for r in rows}):
            subset = [r for r in rows if r["decoupler"] == decoupler]
            ax.scatter(
                [r[variable] for r in subset],
                _errors(subset),
                s=4,
                alpha=0.4,
                color=_colour(decoupler),
                label=decoupler,
            )
        ax.set_yscale("log")
        ax.set_xlabel(variable)
        ax.set_ylabel("sup error [m]")
    for ax in list(axes.flat)[len(variables) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def campaign_figures(rows: list[dict], root: Path) -> list[Path]:
    """Every figure the rows allow, written into ``root``."""
    if not rows:
        return []
    written = [plot_error_distributions(rows, root / "errors_by_gait_period.png")]
    if rows[0].get("wind_speed_m_s") is not None:
        written.append(
            plot_error_against(
                rows, ["wind_speed_m_s"], root / "error_vs_wind.png", "sup error against the mean wind speed"
            )
        )
    model_errors = [v for v in _MODEL_ERRORS if rows[0].get(v) is not None]
    if model_errors:
        written.append(
            plot_error_against(
                rows, model_errors, root / "error_vs_model_errors.png", "sup error against each drawn model error"
            )
        )
    return written
