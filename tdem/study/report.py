"""The one report writer of every study: ``study.json``, ``study.md`` and the plots of a sweep
(``tdem study sweep``: each quantity against the values, ``study.png``) and of error against run
time (``tdem study timestep`` and ``stiffness``, and a sweep of a numerical setting: error
against wall time, log-log, ``study.png`` / ``error-<scene>.png``)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tdem.io.run_folder import write_json
from tdem.study.runs import format_value

# The quantities drawn in a sweep's study.png (the reported ones that are there), one panel each.
PLOTTED = ("CN.all", "CN.large", "CN.small", "CN.large-small", "packing density.global",
           "mean height.small", "Lacey index (small)", "local packing density.large")
# Relative errors below this are round-off (the same bed to the last digits), not shown.
ROUND_OFF = 1e-12


def markdown(result: dict) -> str:
    """A study's tables in Markdown, whichever study it is."""
    return sweep_markdown(result) if result["kind"] == "sweep" else error_markdown(result)


def write(result: dict, out: Path) -> Path:
    """``study.json``, ``study.md`` and the plots of a study's ``result`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "study.json", result, default=format_value)
    (out / "study.md").write_text(markdown(result), encoding="utf-8")
    if result["kind"] == "sweep":
        sweep_plot(result, out / "study.png")
        for scene, study in result.get("error_against_run_time", {}).items():
            error_plot(study, out / f"error-{scene.replace(' ', '_')}.png")
    else:
        error_plot(result, out / "study.png")
    return out


# ----------------------------------------------------------------------------- a sweep
def _number(value) -> str:
    return "—" if value is None else f"{value:.4g}"


def _whole(value) -> str:
    return "—" if value is None else f"{value:.0f}"


def _signed(value) -> str:
    return "—" if value is None else f"{value:+.3g}"


def sweep_markdown(result: dict) -> str:
    key, values = result["key"], result["values"]
    labels = [format_value(value) for value in values]
    lines = [f"# Sweep of {key} over {', '.join(labels)}", "",
             f"Scenes: {', '.join(result['scenes'])}; seeds {' '.join(map(str, result['seeds']))}. Each cell: the "
             "mean ± standard deviation over the seeds; beside it the change from the first value, **bold** where "
             f"it is beyond {result['rule']['real_standard_errors']:g} standard errors of the seed spread "
             "(`tdem compare`'s rule).", ""]
    for scene, rows in result["cells"].items():
        lines += [f"## {scene}", "", "| quantity | " + " | ".join(f"{key} = {label}" for label in labels) + " |",
                  "|---|" + "---|" * len(rows)]
        lines.append("| runs (steps, wall s) | " + " | ".join(
            f"{len(row['seeds'])} ({_whole(row['steps'])}, {_whole(row['wall_seconds'])})" for row in rows) + " |")
        for quantity in result["quantities"]:
            cells = []
            for row in rows:
                mean, sd = row["mean"][quantity], row["sd"][quantity]
                text = _number(mean) + (f" ± {sd:.2g}" if sd is not None else "")
                change = row["change"][quantity]
                if change["verdict"] != "reference":
                    delta = _signed(change["change"])
                    text += f" ({'**' + delta + '**' if change['real'] else delta})"
                cells.append(text)
            lines.append(f"| {quantity} | " + " | ".join(cells) + " |")
        lines.append("")
    if result["conclusions"]:
        lines += ["## The thesis' conclusions at each value", "",
                  "The verdict of each conclusion from the runs at that value (the thesis comparison in "
                  f"`{key}=<value>/compare.md`), with the scene-to-scene difference over the complexity range "
                  "± its standard error (conclusion 10: Pearson's r and p; 6: runs with the split peak).", "",
                  "| conclusion | " + " | ".join(labels) + " | the same at every value |",
                  "|---|" + "---|" * (len(labels) + 1)]
        for conclusion in result["conclusions"]:
            cells = [item["verdict"] if _measure(item) in item["verdict"] else f"{item['verdict']} ({_measure(item)})"
                     for item in conclusion["at_values"]]
            lines.append(f"| {conclusion['number']}: {conclusion['wording']} | " + " | ".join(cells)
                         + f" | {'yes' if conclusion['stable'] else '**no**'} |")
        lines.append("")
    for scene, study in result.get("error_against_run_time", {}).items():
        lines += [error_markdown(study).replace("# ", "## ", 1)]
    text = "\n".join(lines)
    return text + (result["left_out_markdown"] or "")


def _measure(item: dict) -> str:
    if "difference" in item:
        error = item.get("standard_error")
        return _signed(item["difference"]) + (f" ± {error:.2g}" if error is not None else "")
    if "pearson_r" in item:
        return "—" if item["pearson_r"] is None else f"r {item['pearson_r']:+.2f}, p {item['p_value']:.2g}"
    return f"{item.get('runs_with_split_peak')} of {item.get('n_runs')} runs"


def sweep_plot(result: dict, path: Path) -> Path:
    """Each plotted quantity's mean ± sd against the values, one line per scene (a log axis
    for positive numbers that span more than a factor of ten)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [q for q in PLOTTED if q in result["quantities"]] or result["quantities"][:6]
    numeric = all(isinstance(value, (int, float)) and not isinstance(value, bool) for value in result["values"])
    x = (np.array(result["values"], dtype=float) if numeric else np.arange(len(result["values"])))
    columns = min(4, max(1, len(shown)))
    rows_of_panels = max(1, math.ceil(len(shown) / columns))
    figure, axes = plt.subplots(rows_of_panels, columns, figsize=(3.6 * columns, 3.0 * rows_of_panels), squeeze=False)
    for panel, quantity in zip(axes.flat, shown):
        for scene, rows in result["cells"].items():
            mean = np.array([np.nan if row["mean"][quantity] is None else row["mean"][quantity] for row in rows])
            sd = np.array([0.0 if row["sd"][quantity] is None else row["sd"][quantity] for row in rows])
            panel.errorbar(x, mean, yerr=sd, marker="o", capsize=3, label=scene)
        if numeric and np.all(x > 0) and x.max() / x.min() > 10:
            panel.set_xscale("log")
        if not numeric:
            panel.set_xticks(x, [format_value(value) for value in result["values"]])
        panel.set_title(quantity, fontsize=9)
        panel.grid(True, alpha=0.3)
    for panel in list(axes.flat)[len(shown):]:
        panel.axis("off")
    axes.flat[0].legend(fontsize=7)
    figure.supxlabel(result["key"])
    figure.suptitle(f"sweep of {result['key']} (mean ± sd over the seeds)", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


# ----------------------------------------------------------------------------- error against run time
def _percent(value) -> str:
    return "—" if value is None else f"{100.0 * value:.3g} %"


def error_markdown(study: dict) -> str:
    quantities = study["quantities"]
    if study["kind"] == "timestep":
        header = ["dt / T_R", "steps", "wall (s)", "steps per contact"] + [f"{q} error" for q in quantities]
        lines = [f"{row['rayleigh_fraction']:g} | {row['steps']} | {row['wall_seconds']:.1f} | "
                 f"{row['steps_per_contact']} | " + " | ".join(_percent(row[q]) for q in quantities)
                 for row in study["rows"]]
        title = ("Time-step study: relative error against theory of each verification scene "
                 "(steps and wall time of stepping: all scenes together, compilation excluded)")
    else:
        setting = study.get("setting_name", "stiffness_scale")
        header = [setting, "seeds", "steps", "wall (s)", "max overlap / d"] + [
            f"{q}: deviation (seed spread)" for q in quantities]
        lines = []
        for row in study["rows"]:
            cells = [f"{row['mean'][q]:.4g}: {_percent(row['deviation'][q])} ({_percent(row['seed_spread'][q])})"
                     for q in quantities]
            wall = "—" if row["wall_seconds"] is None else f"{row['wall_seconds']:.1f}"
            overlap = "—" if row["max_overlap_ratio"] is None else f"{100 * row['max_overlap_ratio']:.3g} %"
            lines.append(f"{row[setting]:g} | {' '.join(map(str, row['seeds']))} | {row['steps']} | "
                         f"{wall} | {overlap} | " + " | ".join(cells))
        title = (f"{'Stiffness' if setting == 'stiffness_scale' else setting} study of {study['scene']}: each "
                 f"quantity's mean over the seeds, its deviation from {setting} = {study['reference_scale']:g} "
                 "and the seed spread "
                 "(relative standard deviation between seeds at that scale)")
    text = "\n".join([f"# {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                     + [f"| {line} |" for line in lines]) + "\n"
    if study.get("recommendation"):
        text += "\n" + _recommendation_text(study["recommendation"])
    return text


def _recommendation_text(recommendation: dict) -> str:
    setting = recommendation.get("setting_name", "stiffness_scale")
    lines = [f"Fastest setting within the seed spread (or 1 % for packing density, 3 % for CN): "
             f"{setting} = {recommendation[setting]:g}", ""]
    for verdict in recommendation["verdicts"]:
        state = "within" if verdict["within"] else "beyond in " + ", ".join(verdict["beyond"])
        unjudged = f"; not judged (one seed, no tolerance): {', '.join(verdict['not_judged'])}" \
            if verdict["not_judged"] else ""
        cost = (f"{verdict['wall_seconds']:.0f} s" if recommendation.get("cost", "wall_seconds") == "wall_seconds"
                else f"{verdict['steps']} steps")
        lines.append(f"- {verdict[setting]:g} ({cost}): {state}{unjudged}")
    return "\n".join(lines) + "\n"


def error_plot(study: dict, path: Path):
    """Error (or deviation) of each quantity against wall time, log-log; the seed spread as a
    band (from the foot of the plot up to the spread) where there is one: a point inside its
    band is within the seed-to-seed noise."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = study["rows"]
    # the cost axis: the one the recommendation was chosen by (steps where a row has no wall time)
    by_steps = study.get("recommendation", {}).get("cost") == "steps"
    wall = np.array([row["steps"] if by_steps else row["wall_seconds"] for row in rows], dtype=float)
    stiffness = study["kind"] in ("stiffness", "setting")  # a sweep's error against run time
    curves = {}
    for quantity in study["quantities"]:
        if stiffness:
            error = np.array([row["deviation"][quantity] or np.nan for row in rows], dtype=float)
            spread = np.array([row["seed_spread"][quantity] or np.nan for row in rows], dtype=float)
        else:
            error, spread = np.array([row[quantity] for row in rows], dtype=float), np.full(len(rows), np.nan)
        error[~(error > ROUND_OFF)] = np.nan
        if np.any(np.isfinite(error)):
            curves[quantity] = (error, spread)
    values = np.concatenate([np.concatenate(pair) for pair in curves.values()]) if curves else np.array([1.0])
    values = values[np.isfinite(values) & (values > 0)]
    foot = float(values.min()) / 3.0 if len(values) else 1e-6

    figure, axes = plt.subplots(figsize=(10, 5.5))
    key = study.get("setting_name", "stiffness_scale") if stiffness else "rayleigh_fraction"
    for number, (quantity, (error, spread)) in enumerate(curves.items()):
        shown = np.isfinite(error)
        line, = axes.plot(wall[shown], error[shown], marker="o", label=quantity)
        if number == 0:  # label the settings once
            for x, y, row in zip(wall[shown], error[shown], np.array(rows, dtype=object)[shown]):
                axes.annotate(f"{row[key]:g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        if np.any(np.isfinite(spread)):
            banded = np.isfinite(spread)
            axes.fill_between(wall[banded], foot, spread[banded], color=line.get_color(), alpha=0.10)
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_ylim(bottom=foot)
    axes.set_xlabel("steps" if by_steps else "wall time (s)")
    axes.set_ylabel(f"relative deviation from {key} = {study['reference_scale']:g}" if stiffness
                    else "relative error")
    axes.set_title(f"{key}: {study['scene']} (bands: seed spread)" if stiffness else "time step (dt / T_R)")
    axes.grid(True, which="both", alpha=0.3)
    if curves:
        axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
