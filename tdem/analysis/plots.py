"""Figures of an analysis (matplotlib, Agg backend, no display needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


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


def write_plots(analysis: dict, run_dir: Path) -> list[Path]:
    out_dir = Path(run_dir) / "plots"
    out_dir.mkdir(exist_ok=True)
    paths = [*plot_rdfs(analysis, out_dir), plot_cn_histograms(analysis, out_dir),
             plot_vertical_profiles(analysis, out_dir), plot_cell_volume_histograms(analysis, out_dir)]
    return [p for p in paths if p is not None]
