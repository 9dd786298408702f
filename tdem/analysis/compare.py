"""``compare_runs``: runs of the thesis models (and any others) side by side, in the shape of the
thesis' Tables 2, 3, 4, 13 and 14 with the thesis' value beside each of ours, the thesis'
conclusions checked, and each quantity plotted against the disruptor complexity.

Runs of one model that differ only in their seed (the resolved cases are equal once
``simulation.seed`` is dropped) form a group: its value is the mean ± sample standard deviation of
the runs. A pour is chaotic, and the thesis had one run per model, so a difference between models
or a trend with complexity is called **real** only when it exceeds its standard error from the
seed-to-seed spread by :data:`REAL_STANDARD_ERRORS`:

- spread σ: the pooled standard deviation of single runs about their model's mean,
  √(Σ_g (n_g − 1) s_g² / Σ_g (n_g − 1)), over the models with two runs or more;
- difference of two models: |m_a − m_b| > 2 σ √(1/n_a + 1/n_b);
- trend: the least-squares line through every run against complexity c (mm); its slope b is real
  when |b| > 2 σ / √Σ_runs (c − c̄)². The change over the complexity range, b·(c_max − c_min), is
  reported beside σ.
Without a model run twice there is no spread, and the verdict says so ("undetermined").
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdem.analysis.analyze import analyze_run
from tdem.analysis.plots import plot_comparison
from tdem.analysis.report import fmt, markdown_table
from tdem.analysis.thesis import MODEL_QUANTITIES, load_thesis_tables, lookup, size_aliases, thesis_model_key
from tdem.io.packing import read_case_resolved
from tdem.io.run_folder import read_json, write_json

REAL_STANDARD_ERRORS = 2.0  # a trend or difference is real beyond this many standard errors (≈ 95 %)
CORRELATION_SIGNIFICANCE = 0.05  # p-value below which a linear relation between two quantities is real
REFERENCE_MODEL = "A"  # differences between models are marked against the model without disruptors
# Quantities whose thesis values are in units inconsistent with the particle sizes: compared as
# ratios to the reference model, ours and the thesis' alike.
RATIO_QUANTITIES = ("control_volume", "mean_radical_cell_volume")
QUANTITY_PATHS = {key: path for key, _, path in MODEL_QUANTITIES}
QUANTITY_PATHS["lacey_small"] = ("segregation", "lacey", "index")  # no thesis value: beyond its tables

# The thesis' tables, as (title, quantity keys, models as columns?)
THESIS_TABLES = (
    ("Table 2: mean coordination number and partial coordination number",
     ("cn_all", "cn_large", "cn_small", "cn_large_large", "cn_small_small"), True),
    ("Table 3: mean vertical position of the small particles (m)", ("mean_z_small_m",), True),
    ("Table 4: control volume and global packing density",
     ("control_volume", "global_packing_density"), False),
    ("Tables 13 and 14: mean radical cell volume and mean local packing densities",
     ("mean_radical_cell_volume", "local_pd_large", "local_pd_small", "local_pd_all"), False),
)
# The thesis' conclusions (chapter 5) on trends with complexity: (number, quantity, claim, wording)
TREND_CONCLUSIONS = (
    ("1", "cn_all", "rises", "the mean CN of all particles increases with disruptor complexity"),
    ("2", "cn_large", "rises", "the mean CN of the large particles increases with complexity"),
    ("3", "cn_small", "rises", "the mean CN of the small particles increases with complexity"),
    ("4", "cn_large_large", "does not rise", "the partial CN large–large does not increase with complexity"),
    ("4", "cn_small_small", "does not rise", "the partial CN small–small does not increase with complexity"),
    ("5", "mean_z_small_m", "falls", "the mean height of the small particles decreases with complexity"),
)

# The rest of the thesis' question (does disruptor complexity change packing and segregation?),
# which its conclusions leave open: (quantity, wording); the verdict says whether it changes.
OPEN_QUESTIONS = (
    ("lacey_small", "mixing: the Lacey index of the small particles (0 segregated, 1 random) changes with complexity"),
    ("global_packing_density", "the global packing density changes with complexity"),
    ("local_pd_large", "the local packing density of the large particles changes with complexity"),
)


@dataclass(frozen=True)
class RunGroup:
    """Runs of one case that differ only in their seed."""

    label: str
    case_name: str
    thesis_key: str | None
    complexity_mm: float | None
    run_dirs: tuple[Path, ...]
    seeds: tuple
    analyses: tuple[dict, ...]

    def values(self, quantity: str) -> list[float]:
        """The finite values of one quantity (a key of MODEL_QUANTITIES), one per run."""
        out = []
        for analysis in self.analyses:
            value = lookup(analysis, QUANTITY_PATHS[quantity], size_aliases(analysis.get("type_diameter_m", {})))
            if value is not None and math.isfinite(value):
                out.append(float(value))
        return out


def load_analysis(run_dir: Path, recompute: bool = False) -> dict:
    path = Path(run_dir) / "analysis.json"
    if recompute or not path.exists():
        return analyze_run(run_dir)
    return read_json(path)


def case_complexity_mm(case: dict) -> float | None:
    """Total disruptor length (mm) of a case's ``builder = "model_X"`` walls, measured on their
    meshes (tdem.geometry.models); None when the case has no such wall."""
    from tdem.geometry.models import builder_wall_complexity_mm

    lengths = [builder_wall_complexity_mm(str(wall.get("builder") or ""), wall.get("builder_params"))
               for wall in case.get("wall", []) or []]
    lengths = [length for length in lengths if length is not None]
    return float(sum(lengths)) if lengths else None


def _case_without_seed(case: dict) -> str:
    stripped = {key: value for key, value in case.items() if key != "simulation"}
    stripped["simulation"] = {k: v for k, v in (case.get("simulation") or {}).items() if k != "seed"}
    return json.dumps(stripped, sort_keys=True, default=str)


def group_runs(run_dirs, recompute: bool = False, thesis_tables: dict | None = None) -> list[RunGroup]:
    """Group run folders by case up to the seed; the same folder given twice (even by two
    spellings of its path) counts once. A group's members are in the order of their resolved
    paths, so that means and spreads do not change in their last bits with the order the folders
    were given in. Groups are ordered by complexity, then label."""
    tables = thesis_tables or load_thesis_tables()
    by_case: dict[str, list[tuple[Path, dict, dict]]] = {}
    given_as: dict[Path, Path] = {}
    for run_dir in map(Path, run_dirs):
        given_as.setdefault(run_dir.resolve(), run_dir)
    for resolved in sorted(given_as):
        run_dir = given_as[resolved]
        case = read_case_resolved(run_dir)
        analysis = load_analysis(run_dir, recompute)
        by_case.setdefault(_case_without_seed(case), []).append((run_dir, case, analysis))
    groups = []
    names = [members[0][2].get("case_name", "") for members in by_case.values()]
    for members in by_case.values():
        case_name = members[0][2].get("case_name", "") or members[0][0].name
        label = case_name
        if names.count(case_name) > 1:  # variants of one case (other overrides): number them
            label = f"{case_name} #{sum(1 for g in groups if g.case_name == case_name) + 1}"
        key = thesis_model_key(case_name)
        key = key if key in tables.get("models", {}) else None
        complexity = case_complexity_mm(members[0][1])
        if complexity is None and key is not None:
            complexity = float(tables["models"][key]["complexity_mm"])
        groups.append(RunGroup(label=label, case_name=case_name, thesis_key=key, complexity_mm=complexity,
                               run_dirs=tuple(m[0] for m in members),
                               seeds=tuple((m[1].get("simulation") or {}).get("seed") for m in members),
                               analyses=tuple(m[2] for m in members)))
    return sorted(groups, key=lambda g: (g.complexity_mm is None, g.complexity_mm or 0.0, g.label))


# ------------------------------------------------------------------ statistics
def mean_and_deviation(values: list[float]) -> tuple[float | None, float | None]:
    """Mean and sample standard deviation (None with fewer than two values)."""
    if not values:
        return None, None
    return float(np.mean(values)), (float(np.std(values, ddof=1)) if len(values) > 1 else None)


def pooled_spread(samples: list[list[float]]) -> float | None:
    """Pooled standard deviation of single runs about their group's mean; None without a group of
    two runs or more."""
    dof = sum(len(s) - 1 for s in samples if len(s) > 1)
    if dof == 0:
        return None
    squares = sum(float(np.sum((np.asarray(s) - np.mean(s)) ** 2)) for s in samples if len(s) > 1)
    return math.sqrt(squares / dof)


def difference_is_real(a: list[float], b: list[float], spread: float | None) -> bool | None:
    """Whether two groups' means differ by more than REAL_STANDARD_ERRORS standard errors."""
    if spread is None or not a or not b:
        return None
    return bool(abs(np.mean(a) - np.mean(b)) > REAL_STANDARD_ERRORS * spread * math.sqrt(1 / len(a) + 1 / len(b)))


def trend(complexities: list[float], samples: list[list[float]]) -> dict:
    """Least-squares line of every run's value against its group's complexity (mm).

    Returns slope (per mm), intercept (value at complexity 0), change over the complexity range, spread σ, the slope's standard error,
    direction ("rises", "falls", "flat") and real (True/False, None without a spread)."""
    x = np.concatenate([[c] * len(s) for c, s in zip(complexities, samples)]) if samples else np.zeros(0)
    y = np.concatenate([np.asarray(s, float) for s in samples]) if samples else np.zeros(0)
    out = {"slope_per_mm": None, "intercept": None, "change_over_range": None, "spread": pooled_spread(samples),
           "slope_standard_error": None, "direction": None, "real": None, "n_runs": int(len(y))}
    sxx = float(np.sum((x - x.mean()) ** 2)) if len(x) else 0.0
    if len(set(x.tolist())) < 2 or sxx == 0:
        return out
    slope = float(np.sum((x - x.mean()) * (y - y.mean())) / sxx)
    out["slope_per_mm"] = slope
    out["intercept"] = float(y.mean() - slope * x.mean())
    out["change_over_range"] = slope * float(x.max() - x.min())
    if out["spread"] is not None:
        error = out["spread"] / math.sqrt(sxx)
        out["slope_standard_error"] = error
        out["real"] = bool(abs(slope) > REAL_STANDARD_ERRORS * error)
    out["direction"] = "flat" if out["real"] is False else ("rises" if slope > 0 else "falls")
    return out


NOT_CONFIRMED = "not confirmed: within the spread"


def _verdict(claim: str, ours: dict, ambiguous: list[str]) -> str:
    """Our verdict on a claim ("rises", "falls", "does not rise") from a :func:`trend`: "agrees",
    "disagrees" (a real trend against the claim), "not confirmed" (no real trend where the claim
    sees one) or "undetermined" (variants of a model, fewer than two complexities, no spread to
    judge by). The claim "changes" (an open question) gets "rises", "falls" or "no change beyond
    the spread"."""
    if ambiguous:
        return f"undetermined: several variants of model {', '.join(ambiguous)}"
    if ours["slope_per_mm"] is None:
        return "undetermined: fewer than two complexities"
    if ours["real"] is None:
        return "undetermined: no model was run twice, so there is no spread"
    rises = ours["real"] and ours["slope_per_mm"] > 0
    falls = ours["real"] and ours["slope_per_mm"] < 0
    if claim == "changes":
        return "rises" if rises else "falls" if falls else "no change beyond the spread"
    if claim == "does not rise":
        return "disagrees" if rises else "agrees"
    if (claim == "rises" and rises) or (claim == "falls" and falls):
        return "agrees"
    return "disagrees" if (rises or falls) else NOT_CONFIRMED


# ------------------------------------------------------------------ the comparison
def build_comparison(groups: list[RunGroup], tables: dict) -> dict:
    """Every number of compare.md: per group mean ± sd of each quantity, thesis values, the thesis'
    conclusions with our verdicts."""
    thesis_groups = [g for g in groups if g.thesis_key is not None]
    keys = [g.thesis_key for g in thesis_groups]
    ambiguous = sorted({k for k in keys if keys.count(k) > 1})
    reference = next((g for g in thesis_groups if g.thesis_key == REFERENCE_MODEL), None)
    quantities = {}
    for quantity, label, _ in MODEL_QUANTITIES:
        samples = [g.values(quantity) for g in groups]
        spread = pooled_spread([s for g, s in zip(groups, samples) if g.thesis_key is not None]
                               or samples)
        reference_values = reference.values(quantity) if reference else []
        rows = {}
        for group, values in zip(groups, samples):
            mean, deviation = mean_and_deviation(values)
            thesis_value = tables["models"][group.thesis_key][quantity] if group.thesis_key else None
            rows[group.label] = {"mean": mean, "sd": deviation, "n": len(values), "thesis": thesis_value,
                                 "differs_from_reference": (difference_is_real(values, reference_values, spread)
                                                            if reference and group.thesis_key
                                                            and group is not reference else None)}
        if quantity in RATIO_QUANTITIES:
            ours_ref = rows[reference.label]["mean"] if reference else None
            thesis_ref = tables["models"][REFERENCE_MODEL][quantity]
            for row in rows.values():
                row["ratio"] = row["mean"] / ours_ref if ours_ref and row["mean"] is not None else None
                row["thesis_ratio"] = row["thesis"] / thesis_ref if row["thesis"] is not None else None
        quantities[quantity] = {"label": label, "spread": spread, "groups": rows}
    conclusions = []
    trend_groups = [g for g in thesis_groups if g.complexity_mm is not None] if not ambiguous else []
    for number, quantity, claim, wording in TREND_CONCLUSIONS:
        complexities = [g.complexity_mm for g in trend_groups]
        ours = trend(complexities, [g.values(quantity) for g in trend_groups])
        thesis_line = trend([tables["models"][g.thesis_key]["complexity_mm"] for g in trend_groups],
                            [[tables["models"][g.thesis_key][quantity]] for g in trend_groups])
        verdict = _verdict(claim, ours, ambiguous)
        conclusions.append({"number": number, "quantity": quantity, "claim": claim, "wording": wording,
                            "ours": ours, "thesis_change_over_range": thesis_line["change_over_range"],
                            "verdict": verdict})
    conclusions.append(_split_peak_conclusion(thesis_groups))
    conclusions.append(_cn_density_conclusion(thesis_groups))
    questions = []
    for quantity, wording in OPEN_QUESTIONS:
        ours = trend([g.complexity_mm for g in trend_groups], [g.values(quantity) for g in trend_groups])
        questions.append({"quantity": quantity, "wording": wording, "ours": ours,
                          "verdict": _verdict("changes", ours, ambiguous)})
    return {"groups": [{"label": g.label, "case_name": g.case_name, "thesis_model": g.thesis_key,
                        "complexity_mm": g.complexity_mm, "seeds": list(g.seeds),
                        "run_dirs": [str(p) for p in g.run_dirs]} for g in groups],
            "quantities": quantities, "conclusions": conclusions, "open_questions": questions,
            "ambiguous_models": ambiguous,
            "rule": {"real_standard_errors": REAL_STANDARD_ERRORS,
                     "correlation_significance": CORRELATION_SIGNIFICANCE}}


def _split_peak_conclusion(groups: list[RunGroup]) -> dict:
    """Conclusion 6: the large particles' RDF has the split second peak (√3 d, 2 d) of a monosized
    packing — in how many runs?"""
    flags = []
    for group in groups:
        for analysis in group.analyses:
            large = size_aliases(analysis.get("type_diameter_m", {})).get("large")
            peaks = analysis.get("rdf", {}).get(large, {}).get("peaks", {}) if large else {}
            if "split_second_peak" in peaks:
                flags.append(bool(peaks["split_second_peak"]))
    n, k = len(flags), sum(flags)
    verdict = ("undetermined: no RDF" if n == 0 else "agrees" if k == n else "disagrees" if k == 0
               else f"partly: {k} of {n} runs")
    return {"number": "6", "quantity": "rdf_large_split_second_peak", "claim": "present",
            "wording": "the RDF of the large particles has the split second peak (√3 d and 2 d) of a monosized packing",
            "ours": {"runs_with_split_peak": k, "n_runs": n}, "verdict": verdict}


def _cn_density_conclusion(groups: list[RunGroup]) -> dict:
    """Conclusion 10: no linear relation between the mean CN and the global packing density
    (Pearson correlation over all runs, real when p < CORRELATION_SIGNIFICANCE)."""
    from scipy.stats import pearsonr

    cn, phi = [], []
    for group in groups:
        for analysis in group.analyses:
            a = lookup(analysis, QUANTITY_PATHS["cn_all"], {})
            b = lookup(analysis, QUANTITY_PATHS["global_packing_density"], {})
            if a is not None and b is not None:
                cn.append(a)
                phi.append(b)
    ours = {"pearson_r": None, "p_value": None, "n_runs": len(cn)}
    verdict = ("undetermined: fewer than three runs" if len(cn) < 3
               else "undetermined: one of the two does not vary between runs")
    if len(cn) >= 3 and np.std(cn) > 0 and np.std(phi) > 0:
        r, p = pearsonr(cn, phi)
        ours.update(pearson_r=float(r), p_value=float(p))
        verdict = "agrees" if p >= CORRELATION_SIGNIFICANCE else "disagrees"
    return {"number": "10", "quantity": "cn_all vs global_packing_density", "claim": "no linear relation",
            "wording": "there is no linear relation between the mean CN and the global packing density",
            "ours": ours, "verdict": verdict}


# ------------------------------------------------------------------ markdown
def _spread_text(sd: float) -> str:
    return f"{sd:.2g}"


def _cell(row: dict, ratio: bool = False, number=fmt, spread=_spread_text) -> str:
    """One group's value: mean ± sd, † where it differs from Model A, the thesis' value in
    parentheses; ``number`` writes the mean and the thesis' value, ``spread`` the sd."""
    mean, sd = (row.get("ratio"), None) if ratio else (row["mean"], row["sd"])
    if mean is None:
        text = "—"
    else:
        text = number(mean) + (f" ± {spread(sd)}" if sd is not None else "")
    if row.get("differs_from_reference"):
        text += " †"
    thesis = row.get("thesis_ratio") if ratio else row.get("thesis")
    return f"{text} ({number(thesis)})" if thesis is not None else text


def render_markdown(comparison: dict, plot_names: list[str] | None = None) -> str:
    groups = comparison["groups"]
    quantities = comparison["quantities"]
    out = ["# Comparison of runs", "",
           "Runs of one case that differ only in the seed are grouped: mean ± sample standard deviation "
           "(n runs). A difference or a trend is called real only when it exceeds "
           f"{REAL_STANDARD_ERRORS:g} standard errors from the seed-to-seed spread (see `tdem.analysis.compare`).", "",
           markdown_table(["group", "case", "complexity (mm)", "runs", "seeds", "run folders"],
                          [[g["label"], g["case_name"], g["complexity_mm"], len(g["run_dirs"]),
                            ", ".join(map(str, g["seeds"])), ", ".join(Path(p).name for p in g["run_dirs"])]
                           for g in groups]), ""]
    thesis_groups = [g for g in groups if g["thesis_model"]]
    if thesis_groups:
        out += ["Values in parentheses: the thesis (LIGGGHTS, one run per model). † : differs from Model A "
                "by more than the spread allows. Volumes are compared as ratios to Model A: the thesis' "
                "control and cell volumes are in units inconsistent with the particle sizes.", ""]
        header_models = [f"{g['thesis_model'] if g['label'] == 'model_' + g['thesis_model'] else g['label']} "
                         f"({fmt(g['complexity_mm'], 4)})" for g in thesis_groups]

        def label(key):
            return (quantities[key]["label"].replace(" (m³)", "") + " ÷ Model A's" if key in RATIO_QUANTITIES
                    else quantities[key]["label"])
        for title, keys, models_as_columns in THESIS_TABLES:
            out += [f"## {title}", ""]
            if models_as_columns:
                rows = [[label(k), *[_cell(quantities[k]["groups"][g["label"]], k in RATIO_QUANTITIES)
                                     for g in thesis_groups]] for k in keys]
                out += [markdown_table(["model (complexity, mm)", *header_models], rows), ""]
            else:
                rows = [[h, *[_cell(quantities[k]["groups"][g["label"]], k in RATIO_QUANTITIES) for k in keys]]
                        for h, g in zip(header_models, thesis_groups)]
                out += [markdown_table(["model (complexity, mm)", *[label(k) for k in keys]], rows), ""]
        out += ["## The thesis' conclusions, checked", ""]
        rows = []
        for c in comparison["conclusions"]:
            ours = c["ours"]
            if "change_over_range" in ours:
                detail = (f"change over the range {fmt(ours['change_over_range'])}, spread σ {fmt(ours['spread'])}, "
                          f"{ours['n_runs']} runs; the thesis' values change by {fmt(c['thesis_change_over_range'])}")
            elif "pearson_r" in ours:
                detail = f"Pearson r {fmt(ours['pearson_r'])}, p {fmt(ours['p_value'])}, {ours['n_runs']} runs"
            else:
                detail = f"{ours['runs_with_split_peak']} of {ours['n_runs']} runs"
            rows.append([c["number"], c["wording"], detail, f"**{c['verdict']}**"])
        out += [markdown_table(["#", "thesis (chapter 5)", "ours", "verdict"], rows), ""]
        out += ["## Beyond the thesis' conclusions", ""]
        rows = [[q["wording"], f"change over the range {fmt(q['ours']['change_over_range'])}, spread σ "
                 f"{fmt(q['ours']['spread'])}, {q['ours']['n_runs']} runs", f"**{q['verdict']}**"]
                for q in comparison["open_questions"]]
        out += [markdown_table(["question", "ours", "verdict"], rows), ""]
    others = [g for g in groups if not g["thesis_model"]]
    if others:
        keys = [k for k, _, _ in MODEL_QUANTITIES if k not in RATIO_QUANTITIES]
        out += ["## Other runs", "",
                markdown_table(["group", *[quantities[k]["label"] for k in keys]],
                               [[g["label"], *[_cell(quantities[k]["groups"][g["label"]]) for k in keys]]
                                for g in others]), ""]
    if plot_names:
        out += ["## Against disruptor complexity", "", *[f"![{p}](plots/{p})" for p in plot_names], ""]
    return "\n".join(out)


# The short form of the comparison that the README shows: (quantity, column, scale to the shown
# unit, decimals), the thesis' tables in one.
SUMMARY_COLUMNS = (
    ("cn_all", "CN all", 1.0, 2), ("cn_large", "CN large", 1.0, 2), ("cn_small", "CN small", 1.0, 2),
    ("cn_large_large", "CN L–L", 1.0, 2), ("cn_small_small", "CN S–S", 1.0, 2),
    ("mean_z_small_m", "z̄ small (mm)", 1e3, 1), ("global_packing_density", "φ global", 1.0, 3),
    ("local_pd_large", "local φ L", 1.0, 3), ("local_pd_small", "local φ S", 1.0, 3),
)
TREND_DIGITS = 3  # significant digits of a change over the complexity range in the summary
SPREAD_DIGITS = 2  # ... and of the spread σ beside it


def render_summary(comparison: dict) -> str:
    """The comparison's verdicts and the thesis' Tables 2, 3, 4 and 13–14 in one table per model,
    as the README shows them (``summary.md``): each conclusion's change from the least to the most
    complex model (the least-squares line's) with the seed spread σ beside the thesis' own change."""
    groups = [g for g in comparison["groups"] if g["thesis_model"]]
    quantities = comparison["quantities"]

    def change(ours: dict) -> str:
        if ours["change_over_range"] is None:
            return "—"
        spread = f" (σ {ours['spread']:.{SPREAD_DIGITS}g})" if ours["spread"] is not None else ""
        return f"{ours['change_over_range']:+.{TREND_DIGITS}g}{spread}"

    rows = []
    for c in comparison["conclusions"]:
        ours = c["ours"]
        if "change_over_range" in ours:
            thesis = c["thesis_change_over_range"]
            detail = change(ours) + (f"; thesis {thesis:+.{TREND_DIGITS}g}" if thesis is not None else "")
        elif "pearson_r" in ours:
            detail = (f"Pearson r {fmt(ours['pearson_r'], 2)}, p {fmt(ours['p_value'], 2)} ({ours['n_runs']} runs)"
                      if ours["pearson_r"] is not None else f"{ours['n_runs']} runs")
        else:
            detail = f"{ours['runs_with_split_peak']} of {ours['n_runs']} runs"
        rows.append([f"{c['number']}. {c['wording']}", detail, f"**{c['verdict']}**"])
    rows += [[f"(open) {q['wording']}", change(q["ours"]), f"**{q['verdict']}**"]
             for q in comparison["open_questions"]]
    ends = [g for g in groups if g["complexity_mm"] is not None]
    span = (f"{min(ends, key=lambda g: g['complexity_mm'])['thesis_model']} → "
            f"{max(ends, key=lambda g: g['complexity_mm'])['thesis_model']}" if ends else "")
    out = [markdown_table(["the thesis concludes", f"tdem, {span} (seed spread σ)", "verdict"], rows), ""]

    def cell(row: dict, scale: float, decimals: int) -> str:
        number = lambda value: f"{value * scale:.{decimals}f}"  # noqa: E731
        return _cell(row, number=number, spread=number)

    table = [[f"{g['thesis_model']} ({g['complexity_mm']:.1f})", len(g["run_dirs"]),
              *[cell(quantities[key]["groups"][g["label"]], scale, decimals)
                for key, _, scale, decimals in SUMMARY_COLUMNS]] for g in groups]
    out += [markdown_table(["model (mm)", "runs", *[column for _, column, _, _ in SUMMARY_COLUMNS]], table), ""]
    return "\n".join(out)


def compare_runs(run_dirs, thesis_tables: str | Path | None = None, recompute: bool = False,
                 out_dir: str | Path | None = None) -> str:
    """The comparison as Markdown. Runs without ``analysis.json`` (or all with ``recompute``) are
    analysed first. With ``out_dir``: also writes ``compare.md``, ``compare.json``,
    ``summary.md`` (:func:`render_summary`) and ``plots/compare_<quantity>.png`` (each quantity
    against disruptor complexity) there."""
    tables = load_thesis_tables(thesis_tables)
    groups = group_runs(run_dirs, recompute, tables)
    comparison = build_comparison(groups, tables)
    plot_names = []
    if out_dir is not None:
        out_dir = Path(out_dir)
        (out_dir / "plots").mkdir(parents=True, exist_ok=True)
        plot_names = [p.name for p in plot_comparison(comparison, out_dir / "plots")]
    markdown = render_markdown(comparison, plot_names)
    if out_dir is not None:
        (out_dir / "compare.md").write_text(markdown, encoding="utf-8")
        (out_dir / "summary.md").write_text(render_summary(comparison), encoding="utf-8")
        write_json(out_dir / "compare.json", comparison)
    return markdown
