"""The figures of an ensemble (``latticefrac ensemble --plot``), drawn without a window.

``plot_ensemble(out_dir, rows, statistics)`` is found by name (``ensemble``) through the
``latticefrac.viewers`` entry points; it reads each run's curve from ``out_dir/runs/*.json`` and
writes ``band.png`` (the load-displacement curves and their band per ``--vary`` group),
``peaks.png`` (a histogram of the peak loads with the fitted Weibull density) and, for a
size study, ``size_effect.png`` (sigma_N against D, log-log, with Bazant's law). Units: N, mm, MPa.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from viz.view import pyplot


def _curves(out_dir: Path, rows: Sequence[Mapping[str, Any]]) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """(displacement, load) of each successful run, by group, in table order."""
    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for row in rows:
        if row.get("error") or not row.get("json"):
            continue
        path = out_dir / str(row["json"])
        if not path.exists():
            continue
        curve = json.loads(path.read_text()).get("curve") or {}
        u, f = curve.get("displacement"), curve.get("load")
        if not u or not f:
            continue
        x = np.array([0.0, *(math.nan if v is None else v for v in u)])
        y = np.array([0.0, *(math.nan if v is None else v for v in f)])
        groups.setdefault(str(row.get("group") or ""), []).append((x, y))
    return groups


def plot_band(out_dir: Path, rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Every run's load (N) against the load-point displacement (mm), thin, and per group the
    mean and the min-max band on a common displacement grid (curves that go back, snap-backs,
    are drawn but left out of the band)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for k, (group, curves) in enumerate(_curves(out_dir, rows).items()):
        color = f"C{k % 10}"
        for x, y in curves:
            ax.plot(x, y, "-", color=color, lw=0.5, alpha=0.35)
        monotone = [(x, y) for x, y in curves if np.all(np.isfinite(x)) and np.all(np.diff(x) >= 0)]
        if monotone:
            grid = np.linspace(0.0, max(float(x[-1]) for x, _ in monotone), 200)
            loads = np.array([np.interp(grid, x, y, right=np.nan) for x, y in monotone])
            shown = np.isfinite(loads).any(axis=0)
            lo, hi = np.nanmin(loads[:, shown], axis=0), np.nanmax(loads[:, shown], axis=0)
            ax.fill_between(grid[shown], lo, hi, color=color, alpha=0.2, lw=0)
            label = f"{group}: mean of {len(monotone)}" if group else f"mean of {len(monotone)} runs"
            ax.plot(grid[shown], np.nanmean(loads[:, shown], axis=0), "-", color=color, lw=1.5, label=label)
    ax.set_xlabel("displacement, mm")
    ax.set_ylabel("load, N")
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    _finish(plt, fig, ax, path)


def _finish(plt: Any, fig: Any, ax: Any, path: Path) -> None:
    """Grid, legend (if anything is labelled), layout, the PNG at ``path``, and the figure closed."""
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_peaks(rows: Sequence[Mapping[str, Any]], statistics: Mapping[str, Any], path: Path) -> None:
    """A histogram (density) of the successful runs' peak loads (N) with the two-parameter
    Weibull density (shape m, scale) fitted to them: one per ``--vary`` group when there are
    groups (``statistics["groups"]``), else over all runs; mean and CV in the legend."""
    from scipy.stats import weibull_min

    plt = pyplot()
    ok = [r for r in rows if not r.get("error") and r.get("peak_load") is not None]
    groups = list(statistics.get("groups") or [{"group": "", **statistics}])
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for k, stats in enumerate(groups):
        color = f"C{k % 10}"
        peaks = np.array([r["peak_load"] for r in ok if str(r.get("group") or "") == stats["group"]])
        if not peaks.size:
            continue
        label = f"{stats['group'] or 'runs'}: {peaks.size}, mean {peaks.mean():.4g} N"
        if stats.get("cv") is not None:
            label += f", CV {stats['cv']:.3f}"
        bins = max(5, min(30, 2 * int(np.sqrt(peaks.size))))
        ax.hist(peaks, bins=bins, density=True, color=color, alpha=0.4, label=label)
        weibull = stats.get("weibull")
        if weibull:
            span = float(np.ptp(peaks))
            x = np.linspace(max(0.0, float(peaks.min()) - span), float(peaks.max()) + span, 300)
            pdf = weibull_min.pdf(x, weibull["shape"], scale=weibull["scale"])
            ax.plot(
                x, pdf, "-", color=color, label=f"Weibull m = {weibull['shape']:.3g}, scale {weibull['scale']:.4g} N"
            )
    ax.set_title(f"peak loads of {len(ok)} runs", fontsize=9)
    ax.set_xlabel("peak load, N")
    ax.set_ylabel("density, 1/N")
    _finish(plt, fig, ax, path)


def plot_size_effect(size_effect: Mapping[str, Any], path: Path) -> None:
    """Nominal strength sigma_N = peak / (thickness D) (MPa) against the size D (mm), log-log:
    every run, the mean per size and Bazant's law sigma_N = B f_t / sqrt(1 + D / D0) as fitted."""
    plt = pyplot()
    points = np.asarray(size_effect["points"], dtype=float).reshape(-1, 2)
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    ax.loglog(points[:, 0], points[:, 1], ".", color="0.5", label="runs")
    ax.loglog(size_effect["size"], size_effect["sigma_N_mean"], "o", color="C0", label="mean per size")
    fit = size_effect["fit"]
    if fit.get("B") is not None:
        d = np.geomspace(min(size_effect["size"]) / 2, max(size_effect["size"]) * 2, 200)
        sigma = fit["B"] * fit["tensile_strength"] / np.sqrt(1.0 + d / fit["D0"])
        ax.loglog(d, sigma, "-", color="C3", label=f"Bazant: B = {fit['B']:.3g}, D0 = {fit['D0']:.3g} mm")
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.set_xticks(size_effect["size"])
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(ScalarFormatter())
    ax.set_xlabel(f"size D ({size_effect['size_key']}), mm")
    ax.set_ylabel("nominal strength sigma_N = P / (t D), MPa")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_ensemble(out_dir: str | Path, rows: Sequence[Mapping[str, Any]], statistics: Mapping[str, Any]) -> list[Path]:
    """Write ``band.png``, ``peaks.png`` and (with ``statistics["size_effect"]``) ``size_effect.png``
    into ``out_dir``; the paths written."""
    out = Path(out_dir)
    written = [out / "band.png", out / "peaks.png"]
    plot_band(out, rows, written[0])
    plot_peaks(rows, statistics, written[1])
    if statistics.get("size_effect"):
        written.append(out / "size_effect.png")
        plot_size_effect(statistics["size_effect"], written[-1])
    return written
