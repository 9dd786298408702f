"""report.md: a human-readable summary of analysis.json with the plots and, for the thesis scenes,
the thesis' values side by side."""
from __future__ import annotations

from pathlib import Path

from tdem.analysis.plots import write_plots
from tdem.analysis.size_classes import MM_PER_M
from tdem.analysis.thesis import load_thesis_tables, thesis_rows


def fmt(value, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def markdown_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def partial_cn_table(coord: dict, names: list[str]) -> str:
    """The partial CN "A-B" of ``coord`` (a coordination dict) as a table, A down and B across."""
    return markdown_table(["A \\ B", *names], [[a, *[coord.get(f"{a}-{b}") for b in names]] for a in names])


def render_report(analysis: dict, plot_names: list[str], thesis_tables: dict | None) -> str:
    names = [k for k in analysis["n_particles"] if k != "all"]
    coord = analysis["coordination"]
    out = [f"# Analysis of `{analysis['case_name']}`", ""]
    if analysis.get("time_s") is not None:
        out += [f"Final state at t = {analysis['time_s']:.4g} s.", ""]
    if analysis.get("run_status") == "interrupted":
        out += ["**The run was interrupted before its end: the bed is not settled**, and these figures "
                "describe a packing still forming (`tdem simulate --resume` goes on).", ""]
    if analysis.get("history_rotation"):
        out += [f"Tangential history rule: `history_rotation = \"{analysis['history_rotation']}\"` "
                + ("(the spring turns with the contact plane, keeping its length: objective under rigid "
                   "rotation)." if analysis["history_rotation"] == "rescale" else
                   "(the spring is only projected onto the contact plane, as in LIGGGHTS 3.8: it "
                   "shrinks as the plane turns)."), ""]
    periodic = analysis.get("periodic")
    if periodic:
        out += [f"Periodic along {', '.join(periodic['axes'])} (periods "
                f"{', '.join(f'{length:.4g}' for length in periodic['period_m'])} m): contacts and the RDF by the "
                "nearest images, densities and radical cells across the periodic faces.", ""]
    out += ["## Particles", markdown_table(["type", "count", "diameter (m)", "mean z (m)"],
            [[n, analysis["n_particles"][n], analysis["type_diameter_m"].get(n),
              analysis["mean_vertical_position_m"].get(n)] for n in names]
            + [["all", analysis["n_particles"]["all"], None, analysis["mean_vertical_position_m"]["all"]]]), ""]
    left = analysis.get("left_domain", {})
    if left.get("count"):
        where = "; ".join(f"t = {time:.3g} s at ({', '.join(f'{x:.3g}' for x in position)}) m"
                          for time, position in zip(left.get("time_s", []), left.get("position_m", [])))
        out += [f"{left['count']} particle(s) left the simulation domain during the run and are not counted "
                f"above ({where + '; log.jsonl, `removed_particles`' if where else 'between the dumps'}).", ""]
    walls = "included" if coord.get("includes_wall_contacts") else "excluded (reported below)"
    out += ["## Coordination number",
            f"Contact when centre distance ≤ (r_i + r_j)(1 + {coord['contact_tolerance']:g}); wall contacts {walls}.",
            "", markdown_table(["", "mean CN"], [[k, coord[k]] for k in ["all", *names]]), "",
            "Partial CN `A-B` = mean number of B-contacts per A-particle:", "",
            partial_cn_table(coord, names), "",
            f"Wall contacts: {analysis['wall_contacts']['total']} in all "
            f"({', '.join(f'{k}: {v}' for k, v in analysis['wall_contacts']['per_wall'].items()) or 'no walls'}).", ""]
    pd = analysis["packing_density"]
    out += ["## Packing density",
            f"Global packing density **{fmt(pd['global'])}** in the control region: {pd['control_region']} "
            f"({pd['control_region_choice']}); volume {fmt(pd['control_volume_m3'])} m³. "
            f"Bed surface at {fmt(analysis['bed_surface_m'])} m.", ""]
    lpd = analysis.get("local_packing_density")
    if lpd:
        hist = lpd.get("cell_volume_histogram", {})
        out += ["Local packing density (radical tessellation, boundary cells "
                f"{'excluded' if lpd['boundary'] == 'exclude' else 'clipped'}; {lpd['n_cells_used']} cells used, "
                f"{lpd['n_cells_excluded']} left out):", "",
                markdown_table(["", "cells used", "mean local φ", "Σ V_sphere / Σ V_cell", "mean cell volume (m³)"],
                               [[k, sum(hist.get(k, {}).get("count", [])), lpd.get(k),
                                 lpd.get("aggregate_by_type", {}).get(k), hist.get(k, {}).get("mean_m3")]
                                for k in names]
                               + [["all", lpd["n_cells_used"], lpd.get("all"), None, lpd["mean_cell_volume_m3"]]]), ""]
    lacey = analysis["segregation"]["lacey"]
    out += ["## Segregation",
            f"Lacey mixing index of `{lacey['type']}` particles: {fmt(lacey['index'])} "
            f"(0 = segregated, 1 = random; {lacey['n_cells']} cells of {fmt(lacey['cell_m'])} m).", ""]
    out += ["## Radial distribution function",
            markdown_table(["", "first peak (m)", "split second peak", "√3 d peak (m)", "2 d peak (m)"],
                           [[k, v["peaks"]["first_peak_m"], v["peaks"]["split_second_peak"],
                             v["peaks"]["sqrt3_peak_m"], v["peaks"]["two_d_peak_m"]]
                            for k, v in {**analysis["rdf"], **analysis.get("rdf_pairs", {})}.items()]), ""]
    out += size_class_sections(analysis)
    if thesis_tables is not None:
        rows = thesis_rows(analysis["case_name"], analysis, thesis_tables)
        if rows:
            out += ["## Beside the thesis", markdown_table(["quantity", "this run", "thesis", "note"],
                                                           [list(r) for r in rows]), ""]
    out += ["## Plots", *[f"![{p}](plots/{p})" for p in plot_names], ""]
    return "\n".join(out)


def size_class_sections(analysis: dict) -> list[str]:
    """The report's sections on size classes and on the size distribution settled against the one
    asked (none for a run whose types have one diameter each)."""
    classes = analysis.get("size_classes")
    if not classes:
        return []
    coord = classes["coordination"]
    names = [c["name"] for c in classes["classes"] if c["count"]]
    out = ["## Size classes",
           f"Particles grouped by diameter ({classes['method']}); each class's quantities as a type's above.", "",
           markdown_table(["class", "count", "mean CN", "mean z (m)", "Lacey index", "RDF first peak (m)"],
                          [[n, next(c["count"] for c in classes["classes"] if c["name"] == n), coord.get(n),
                            classes["mean_vertical_position_m"].get(n), classes["lacey"][n]["index"],
                            classes["rdf"][n]["peaks"]["first_peak_m"]] for n in names]), "",
           "Partial CN between size classes (mean number of B-class contacts per A-class particle):", "",
           partial_cn_table(coord, names), ""]
    curves = analysis.get("size_distribution") or {}
    if curves:
        out += ["## Size distribution",
                "Settled against asked, by mass (sieve curve: plots/size_distribution.png):", "",
                markdown_table(["type", "distribution", "d10 settled / asked (mm)", "d50 settled / asked (mm)",
                                "d90 settled / asked (mm)", "largest passing difference"],
                               [[name, f"{c['distribution']['distribution']} by {c['distribution']['by']}",
                                 *[f"{c[key]['settled'] * MM_PER_M:.3f} / {c[key]['asked'] * MM_PER_M:.3f}"
                                   for key in ("d10_m", "d50_m", "d90_m")], c["max_passing_difference"]]
                                for name, c in curves.items()]), ""]
    return out


def write_report(run_dir: Path, analysis: dict, thesis_tables=None, plots: bool = True) -> Path:
    run_dir = Path(run_dir)
    plot_names = [p.name for p in write_plots(analysis, run_dir)] if plots else []
    tables = load_thesis_tables(thesis_tables)
    path = run_dir / "report.md"
    path.write_text(render_report(analysis, plot_names, tables), encoding="utf-8")
    return path
