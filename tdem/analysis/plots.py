"""Figures of an analysis (matplotlib, Agg backend, no display needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt  # noqa: E402

from tdem.analysis.size_classes import MM_PER_M

matplotlib.use("Agg")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_rdfs(analysis: dict, out_dir: Path) -> list[Path]:
    """One figure per type: g against r/d, with the √3 d and 2 d marks."""
    paths = []
    for name, rdf in analysis.get("rdf", {}).items():
        d = rdf["diameter_m"]
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot([r / d for r in rdf["r_m"]], [g if g is not None else float("nan") for g in rdf["g"]], lw=1)
        for mark in (1.0, 3**0.5, 2.0):
            ax.axvline(mark, color="0.7", lw=0.6, ls="--")
        ax.axhline(1.0, color="0.5", lw=0.6)
        ax.set_xlabel(f"r / d  (d = {d * 1e3:.3g} mm)")
        ax.set_ylabel("g(r)")
        ax.set_title(f"RDF of {name} particles ({rdf['edge_correction']} edge correction)")
        paths.append(_save(fig, out_dir / f"rdf_{name}.png"))
    return paths


def plot_cn_histograms(analysis: dict, out_dir: Path) -> Path:
    hist = analysis["coordination_histogram"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    names = [n for n in hist if n != "all"] or ["all"]
    width = 0.8 / len(names)
    for k, name in enumerate(names):
        z, count = hist[name]["z"], hist[name]["count"]
        total = max(sum(count), 1)
        ax.bar([zi + (k - (len(names) - 1) / 2) * width for zi in z], [c / total for c in count], width, label=name)
    ax.set_xlabel("number of contacts Z")
    ax.set_ylabel("fraction of particles")
    ax.set_title(f"Coordination number distribution (tolerance {analysis['coordination']['contact_tolerance']:g})")
    ax.legend()
    return _save(fig, out_dir / "cn_histogram.png")


def plot_vertical_profiles(analysis: dict, out_dir: Path) -> Path:
    prof = analysis["segregation"]["vertical_profile"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(7, 4), sharey=True)
    z = prof["z_m"]
    for name, frac in prof["number_fraction"].items():
        a1.plot([f if f is not None else float("nan") for f in frac], z, marker=".", label=name)
    a1.set_xlabel("number fraction")
    a1.set_ylabel("z (m)")
    a1.legend()
    a2.plot(prof["packing_density"], z, marker=".", color="k", label="all")
    for name, phi in prof["packing_density_by_type"].items():
        a2.plot(phi, z, lw=0.8, label=name)
    a2.set_xlabel("packing density of slab")
    a2.legend()
    fig.suptitle("Vertical profiles")
    return _save(fig, out_dir / "vertical_profiles.png")


def plot_cell_volume_histograms(analysis: dict, out_dir: Path) -> Path | None:
    """One panel per type: fraction of the used radical cells against cell volume (m³), mean marked."""
    histograms = (analysis.get("local_packing_density") or {}).get("cell_volume_histogram") or {}
    histograms = {name: h for name, h in histograms.items() if h["count"]}
    if not histograms:
        return None
    fig, axes = plt.subplots(1, len(histograms), figsize=(3.5 * len(histograms) + 1, 3.5), squeeze=False)
    for ax, (name, h) in zip(axes[0], histograms.items()):
        edges, count = h["edges_m3"], h["count"]
        total = max(sum(count), 1)
        ax.stairs([c / total for c in count], edges, fill=True, alpha=0.7)
        ax.axvline(h["mean_m3"], color="k", lw=0.8, ls="--", label=f"mean {h['mean_m3']:.3g} m³")
        ax.set_xlabel("radical cell volume (m³)")
        ax.set_title(f"{name} ({total} cells)")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("fraction of cells")
    fig.suptitle("Radical (Laguerre) cell volumes")
    return _save(fig, out_dir / "cell_volume_histogram.png")


def plot_size_distribution(analysis: dict, out_dir: Path) -> Path | None:
    """One panel per type with a size distribution: its sieve curve (% passing by mass against
    diameter, mm) as settled beside the one its distribution asks for."""
    curves = analysis.get("size_distribution") or {}
    if not curves:
        return None
    fig, axes = plt.subplots(1, len(curves), figsize=(4.5 * len(curves) + 1, 3.6), squeeze=False)
    for ax, (name, curve) in zip(axes[0], curves.items()):
        # from 0 % at the smallest diameter, so that the first step shows
        d_mm = [curve["diameter_m"][0] * MM_PER_M, *[d * MM_PER_M for d in curve["diameter_m"]]]
        steps = "steps-post" if curve["distribution"]["distribution"] == "discrete" else "default"
        ax.plot(d_mm, [0.0, *[100.0 * f for f in curve["passing_by_mass"]["asked"]]], ds=steps, color="0.3",
                ls="--", label=f"asked ({curve['distribution']['distribution']}, by {curve['distribution']['by']})")
        ax.plot(d_mm, [0.0, *[100.0 * f for f in curve["passing_by_mass"]["settled"]]], ds="steps-post",
                color="C0", label=f"settled ({curve['n_particles']} particles)")
        ax.set_xlabel("diameter (mm)")
        ax.set_title(f"{name}: largest difference {100.0 * curve['max_passing_difference']:.2g} %")
        ax.set_ylim(0.0, 100.0)
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("passing by mass (%)")
    fig.suptitle("Size distribution (sieve curve)")
    return _save(fig, out_dir / "size_distribution.png")


def plot_comparison(comparison: dict, out_dir: Path) -> list[Path]:
    """One figure per quantity of a :func:`.compare.build_comparison`: our mean ± standard deviation
    of each group against its disruptor complexity (mm), the least-squares line through the runs,
    and the thesis' values; volumes as ratios to Model A."""
    groups = [g for g in comparison["groups"] if g["complexity_mm"] is not None]
    if not groups:
        return []
    paths = []
    for quantity, data in comparison["quantities"].items():
        rows = [data["groups"][g["label"]] for g in groups]
        ratio = "ratio" in rows[0]
        mean = [row["ratio"] if ratio else row["mean"] for row in rows]
        if all(m is None for m in mean):
            continue
        scale = [1.0 if not ratio or row["mean"] in (None, 0) else row["ratio"] / row["mean"] for row in rows]
        sd = [(row["sd"] or 0.0) * k for row, k in zip(rows, scale)]
        x = [g["complexity_mm"] for g in groups]
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        ax.errorbar(x, [m if m is not None else float("nan") for m in mean], yerr=sd, fmt="o", capsize=3,
                    label="tdem (mean ± sd over seeds)")
        thesis = [row.get("thesis_ratio") if ratio else row.get("thesis") for row in rows]
        if any(t is not None for t in thesis):
            ax.plot(x, [t if t is not None else float("nan") for t in thesis], "s", mfc="none", color="C3",
                    label="thesis (LIGGGHTS)")
        for conclusion in comparison["conclusions"]:
            fit = conclusion["ours"] if conclusion["quantity"] == quantity else {}
            if fit.get("slope_per_mm") is not None and not ratio:
                ends = (min(x), max(x))
                real = fit["real"]
                ax.plot(ends, [fit["intercept"] + fit["slope_per_mm"] * v for v in ends], "--", color="C0", lw=0.8,
                        label="least-squares trend" + ("" if real is None else " (real)" if real
                                                       else " (within the spread)"))
        labelled = []
        for g, m in zip(groups, mean):
            if m is not None:  # models of equal complexity (D, E) get their labels one under the other
                below = labelled.count(g["complexity_mm"])
                labelled.append(g["complexity_mm"])
                ax.annotate(g["thesis_model"] or g["label"], (g["complexity_mm"], m), textcoords="offset points",
                            xytext=(4, 4 - 10 * below), fontsize=8)
        ax.set_xlabel("disruptor complexity (mm)")
        ax.set_ylabel(data["label"] + (" ÷ Model A" if ratio else ""))
        ax.legend(fontsize=8)
        paths.append(_save(fig, out_dir / f"compare_{quantity}.png"))
    return paths


def write_plots(analysis: dict, run_dir: Path) -> list[Path]:
    out_dir = Path(run_dir) / "plots"
    out_dir.mkdir(exist_ok=True)
    paths = [*plot_rdfs(analysis, out_dir), plot_cn_histograms(analysis, out_dir),
             plot_vertical_profiles(analysis, out_dir), plot_cell_volume_histograms(analysis, out_dir),
             plot_size_distribution(analysis, out_dir)]
    return [p for p in paths if p is not None]
