"""Error against run time (``tdem study``): what a larger time step or softer particles cost.

* :func:`timestep_study` sweeps the time step, as a fraction of the Rayleigh time, over the
  verification scenes and measures each against theory: an elastic head-on impact of two
  spheres (Hertz contact duration and maximum overlap), a damped impact on a wall (restitution
  against the case's coefficient), an oblique sliding impact on a wall (rebound spin against the
  Coulomb impulse theory) and a sphere rolling down an incline (acceleration 5/7 g sin θ).
* :func:`stiffness_study` runs a packing scene at several ``stiffness_scale`` values (and seeds)
  as a sweep (:mod:`tdem.sweep`) and gives the deviation of every reported quantity from the
  stiffest run beside the seed-to-seed spread (:func:`error_against_run_time`, also what a sweep
  of any numerical setting reports): a pour is chaotic, so a deviation within the spread is no
  error.

Both write ``study.json``, ``study.md`` and ``study.png`` (error against run time, log-log) into
the output folder.
"""
from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path

import numpy as np

from .case import STANDARD_GRAVITY

DEFAULT_FRACTIONS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
DEFAULT_SCALES = (1.0, 1e-1, 1e-2, 1e-3, 1e-4)
STIFFNESS_KEY = "simulation.stiffness_scale"
# the verification scenes of the time-step study
IMPACT_SPEED = 1.0  # m/s, head-on elastic impact of two 10 mm spheres
WALL_IMPACT = {"diameter": 0.02, "speed": 5.0, "restitution": 0.5}  # damped impact on a wall
# oblique sliding impact, with pure Coulomb friction (LIGGGHTS' default tangential damping and
# attractive normal force at e = 0.5 deviate from the impulse theory by 16 % at any step: a
# property of the law, README "Physics"; this study is after the step's error)
OBLIQUE = {"diameter": 0.01, "speed": 2.0, "angle_deg": 70.0, "restitution": 0.5, "friction": 0.3,
           "contact": {"tangential_damping": False, "limit_force": True}}
INCLINE = {"angle_deg": 20.0, "friction": 0.5, "settle_s": 0.01, "measure_s": 0.05}


def relative_error(measured: float, expected: float) -> float:
    return abs(measured - expected) / abs(expected)


# ----------------------------------------------------------------------------- time step
def timestep_row(fraction: float) -> dict:
    """Errors against theory of every verification scene at dt = ``fraction`` · T_R, with the
    steps and the wall time of stepping (s, compilation excluded) they took together."""
    from .simulation import Simulation
    from .verification import hertz_impact_theory, impact_case, incline_case, measure_impact

    row = {"rayleigh_fraction": fraction, "steps": 0, "wall_seconds": 0.0}

    def timed(make, measure):
        sim = Simulation(make())
        start = time.perf_counter()
        value = measure(sim)
        # stepping only: the first launch's compilation is taken out
        row["wall_seconds"] += time.perf_counter() - start - (sim.first_step_seconds or 0.0)
        row["steps"] += sim.step_count
        return sim, value

    sim, result = timed(lambda: impact_case("sphere", speed=IMPACT_SPEED, restitution=1.0,
                                            rayleigh_fraction=fraction), measure_impact)
    theory = hertz_impact_theory(sim)
    row["contact_duration"] = relative_error(result.contact_duration, theory["contact_duration"])
    row["max_overlap"] = relative_error(result.max_overlap, theory["max_overlap"])
    row["steps_per_contact"] = result.steps_in_contact

    wall = WALL_IMPACT
    _, result = timed(lambda: impact_case("wall", diameter=wall["diameter"], speed=wall["speed"],
                                          restitution=wall["restitution"], rayleigh_fraction=fraction),
                      measure_impact)
    row["restitution"] = relative_error(result.velocity_after[0, 2] / -result.velocity_before[0, 2],
                                        wall["restitution"])

    oblique = OBLIQUE
    _, result = timed(lambda: impact_case("wall", diameter=oblique["diameter"], speed=oblique["speed"],
                                          restitution=oblique["restitution"], friction=oblique["friction"],
                                          angle_deg=oblique["angle_deg"], contact=oblique["contact"],
                                          rayleigh_fraction=fraction),
                      measure_impact)
    normal_speed = oblique["speed"] * math.cos(math.radians(oblique["angle_deg"]))
    restitution = result.velocity_after[0, 2] / normal_speed
    impulse_per_mass = oblique["friction"] * (1.0 + restitution) * normal_speed  # sliding throughout
    spin = 5.0 * impulse_per_mass / oblique["diameter"]  # ω' = J r / I = 5 J / (2 m r)
    row["rebound_spin"] = relative_error(result.angular_velocity_after[0, 1], spin)

    incline = INCLINE

    def roll(sim):
        sim.advance(int(incline["settle_s"] / sim.time_step))
        start_time, start_speed = sim.time, sim.particles(["velocity"])["velocity"][0, 0]
        sim.advance(int(incline["measure_s"] / sim.time_step))
        return (sim.particles(["velocity"])["velocity"][0, 0] - start_speed) / (sim.time - start_time)

    _, acceleration = timed(lambda: incline_case(incline["angle_deg"], incline["friction"],
                                                 rayleigh_fraction=fraction), roll)
    row["rolling_acceleration"] = relative_error(
        acceleration, 5.0 / 7.0 * STANDARD_GRAVITY * math.sin(math.radians(incline["angle_deg"])))
    return row


TIMESTEP_QUANTITIES = ("contact_duration", "max_overlap", "restitution", "rebound_spin",
                       "rolling_acceleration")


def timestep_study(fractions=DEFAULT_FRACTIONS) -> dict:
    rows = [timestep_row(float(fraction)) for fraction in sorted(fractions)]
    return {"kind": "timestep", "quantities": list(TIMESTEP_QUANTITIES), "rows": rows}


# ----------------------------------------------------------------------------- error against run time
def _flatten(prefix: str, value, out: dict):
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), item, out)
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and value is not None:
        out[prefix] = float(value)


def reported_quantities(analysis: dict) -> dict:
    """The quantities studies compare, from a run's ``analysis.json``: mean CN (all, per type,
    partial), global and local packing density, mean height per type, the Lacey index of the
    type it is computed for (the small spheres), RDF first-peak height per type."""
    values: dict = {}
    coordination = {key: value for key, value in analysis.get("coordination", {}).items()
                    if key not in ("contact_tolerance", "includes_wall_contacts", "n_contacts")}
    _flatten("CN", coordination, values)
    _flatten("packing density", {"global": analysis.get("packing_density", {}).get("global")}, values)
    local = analysis.get("local_packing_density", {})
    _flatten("local packing density", {key: local.get(key) for key in analysis.get("n_particles", {})}, values)
    _flatten("mean height", analysis.get("mean_vertical_position_m", {}), values)
    lacey = analysis.get("segregation", {}).get("lacey", {})
    _flatten(f"Lacey index ({lacey.get('type')})", lacey.get("index"), values)
    for kind, rdf in analysis.get("rdf", {}).items():
        _flatten(f"RDF first peak {kind}", rdf.get("peaks", {}).get("first_peak_g"), values)
    return values


def logged_wall_seconds(records: list[dict]) -> float | None:
    """A run's stepping wall time (s) from its log: the sum over its segments (a resumed run's
    log starts its clock again at the resume)."""
    total, last = 0.0, 0.0
    for record in records:
        wall = float(record.get("wall_seconds", 0.0))
        if wall < last:
            total += last
        last = wall
    return total + last if records else None


def run_row(out: Path, seed: int) -> dict:
    """What a study takes from a finished run folder: its seed, stepping wall time (from its log;
    an older stiffness study's ``study_wall_seconds.txt`` where there is one), steps, largest
    overlap and reported quantities. A published copy (no ``log.jsonl``) has no wall time and no
    largest overlap (None), its steps from its final state."""
    from .io.run_folder import RunFile, read_compact_final, read_json, read_log

    out = Path(out)
    timing = out / "study_wall_seconds.txt"
    analysis = read_json(out / "analysis.json")
    records = read_log(out) if (out / "log.jsonl").is_file() else []
    if records:
        steps = int(records[-1]["step"])
    elif (out / "final.npz").is_file():
        steps = int(read_compact_final(out / "final.npz")["step"])
    else:
        with RunFile(out) as run:
            steps = int(run.read("final", datasets=())["step"])
    return {"seed": seed,
            "wall_seconds": float(timing.read_text()) if timing.is_file() else logged_wall_seconds(records),
            "steps": steps,
            "max_overlap_ratio": max(record["max_overlap_ratio"] for record in records) if records else None,
            "values": reported_quantities(analysis)}


def read_study_run(folder: Path, key: str = STIFFNESS_KEY) -> dict:
    """A finished run folder of any study (or the compact copy ``--publish`` keeps: ``case.toml``,
    ``analysis.json``, ``final.npz``) as :func:`run_row` reads it, with ``setting``: the value of
    ``key`` its resolved case gives."""
    from .io.run_folder import read_toml

    case = read_toml(folder / "case.toml")
    table, _, name = key.partition(".")
    for section, entry in ((table, name), ("simulation", "seed")):
        if entry not in case.get(section, {}):
            raise ValueError(f"{folder / 'case.toml'}: [{section}].{entry} is missing (a run folder's "
                             "case.toml is the resolved case, with every key)")
    section, seed = case[table], int(case["simulation"]["seed"])
    return {**run_row(folder, seed), "setting": section[name]}


def finished_runs(out: Path, name: str, seeded_studies=(), key: str = STIFFNESS_KEY) -> list[dict]:
    """Every finished run of the scene ``name`` in a study folder ``out``, whatever its values of
    ``key`` and seeds (a study whose runs were started separately, or on other machines): the
    sweep's folders ``OUT/<key>=<value>/<name>-seed<k>`` (and an older stiffness study's
    ``OUT/<name>-s<scale>-seed<k>``); and every analysed run of the scene in each of
    ``seeded_studies`` (``tdem reproduce`` folders or their published copies), at the value
    their cases give."""
    from .sweep import collect, scene_of

    _, outcomes = collect(key, out)
    runs = [{**run_row(outcome.run_dir, outcome.seed), "setting": outcome.value} for outcome in outcomes
            if scene_of(outcome.run_dir) == name]
    legacy = re.compile(rf"^{re.escape(name)}-s(.+)-seed(\d+)$")
    runs += [read_study_run(folder, key) for folder in sorted(Path(out).glob(f"{name}-s*-seed*"))
             if legacy.match(folder.name) and (folder / "study_wall_seconds.txt").exists()]
    for study_dir in seeded_studies:
        for folder in sorted(Path(study_dir).glob(f"{name}-seed*")):
            if (folder / "analysis.json").is_file() and (folder / "case.toml").is_file():
                runs.append(read_study_run(folder, key))
    if not runs:
        raise ValueError(f"no finished runs of {name} in {out} (folders {key}=<value>/{name}-seed<k> with "
                         "analysis.json)")
    return runs


def error_against_run_time(runs: list[dict], key: str, scene: str, reference: str = "largest",
                           values=None) -> dict:
    """Per value of ``key`` (each run's ``setting``), the mean over its seeds of each quantity,
    its deviation (relative) from the most accurate value (``reference``: "largest", "smallest"
    or "first" of ``values``) and the seed spread (relative standard deviation at that value,
    when it has several seeds); the steps, wall time and largest overlap they cost, and the
    fastest value within the spread (:func:`recommend`)."""
    settings = sorted({run["setting"] for run in runs}, reverse=reference == "largest")
    if reference == "first" and values:
        settings = [value for value in values if value in settings] + [s for s in settings if s not in values]
    names = sorted(set.intersection(*(set(run["values"]) for run in runs)))
    setting_name = key.rpartition(".")[2]
    rows = []
    for setting in settings:
        mine = [run for run in runs if run["setting"] == setting]
        row = {setting_name: setting, "seeds": [run["seed"] for run in mine],
               "wall_seconds": mean_of_known(run["wall_seconds"] for run in mine),
               "steps": int(np.mean([run["steps"] for run in mine])),
               "max_overlap_ratio": max_of_known(run["max_overlap_ratio"] for run in mine),
               "mean": {}, "seed_spread": {}}
        for quantity in names:
            values_here = np.array([run["values"][quantity] for run in mine])
            row["mean"][quantity] = float(values_here.mean())
            row["seed_spread"][quantity] = (float(values_here.std(ddof=1) / abs(values_here.mean()))
                                            if len(values_here) > 1 and values_here.mean() else None)
        rows.append(row)
    first = rows[0]["mean"]
    for row in rows:
        row["deviation"] = {quantity: (abs(row["mean"][quantity] - first[quantity]) / abs(first[quantity])
                                       if first[quantity] else None) for quantity in names}
    result = {"kind": "stiffness" if key == STIFFNESS_KEY else "setting", "key": key, "setting_name": setting_name,
              "scene": scene, "seeds": sorted({run["seed"] for run in runs}), "quantities": names, "rows": rows,
              "reference_scale": settings[0]}
    result["recommendation"] = recommend(result)
    return result


def stiffness_study(scene: tuple[str, Path], name: str, scales=DEFAULT_SCALES, seeds=(1,),
                    out: Path = Path("runs/study"), quick: bool = False, overrides: dict | None = None,
                    collect: bool = False, cluster=None, progress: bool = True, seeded_studies=(),
                    arch: str = "cpu") -> dict:
    """The sweep of ``simulation.stiffness_scale`` (:func:`tdem.sweep.sweep_runs`) over one scene, a
    (label, case file) pair whose resolved case is named ``name``, read as error against run
    time: the deviation of each quantity from the stiffest scale beside the seed spread, over
    every finished run of the scene in ``out`` (:func:`finished_runs`: this call's and earlier
    ones', with those of ``seeded_studies``). ``collect``: run nothing."""
    if not collect:
        from .sweep import sweep_runs

        sweep_runs(STIFFNESS_KEY, [float(scale) for scale in scales], [scene], list(seeds), quick, overrides, out,
                   cluster, progress, arch)
    return error_against_run_time(finished_runs(out, name, seeded_studies), STIFFNESS_KEY, name)


def mean_of_known(values):
    """The mean of the values that are known (None when none is: runs of a published study)."""
    known = [value for value in values if value is not None]
    return float(np.mean(known)) if known else None


def max_of_known(values):
    """The largest of the values that are known (None when none is)."""
    known = [value for value in values if value is not None]
    return max(known) if known else None


# Tolerances of the choice of defaults (issue 9): a deviation within the seed spread is no
# error; beyond it, packing densities may deviate by 1 % and coordination numbers by 3 %.
TOLERANCES = {"packing density": 0.01, "local packing density": 0.01, "CN": 0.03}


def tolerance(quantity: str) -> float:
    """The fixed tolerance of a quantity (0 where only the seed spread counts)."""
    head = quantity.split(".")[0]
    return TOLERANCES.get(head, 0.0)


def recommend(study: dict) -> dict:
    """The fastest scale whose every quantity deviates from the reference by no more than the
    seed spread (the larger of its own and the reference's) or the quantity's tolerance; with the
    quantities that decided it. A quantity with no spread (one seed) and no tolerance is not
    judged, and says so."""
    rows = study["rows"]
    reference = rows[0]
    setting = study.get("setting_name", "stiffness_scale")
    verdicts = []
    for row in rows:
        failing, unjudged = [], []
        for quantity in study["quantities"]:
            deviation = row["deviation"][quantity]
            spreads = [value for value in (row["seed_spread"][quantity], reference["seed_spread"][quantity])
                       if value is not None]
            allowed = max(spreads + [tolerance(quantity)])
            if deviation is None:
                continue
            if not spreads and not tolerance(quantity):
                unjudged.append(quantity)
            elif deviation > allowed:
                failing.append(quantity)
        verdicts.append({setting: row[setting], "wall_seconds": row["wall_seconds"],
                         "steps": row.get("steps"), "within": not failing, "beyond": failing,
                         "not_judged": unjudged})
    acceptable = [verdict for verdict in verdicts if verdict["within"]]
    # the cost: wall time where every row has one, else the steps (a scene's cost per step does
    # not depend on its stiffness)
    cost = "wall_seconds" if all(row["wall_seconds"] is not None for row in rows) else "steps"
    fastest = min(acceptable, key=lambda verdict: verdict[cost])
    return {setting: fastest[setting], "setting_name": setting, "cost": cost, "verdicts": verdicts}


# ----------------------------------------------------------------------------- output
def _percent(value) -> str:
    return "—" if value is None else f"{100.0 * value:.3g} %"


def markdown(study: dict) -> str:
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


# Relative errors below this are round-off (the same bed to the last digits), not shown.
ROUND_OFF = 1e-12


def plot(study: dict, path: Path):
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


def write(study: dict, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(study, indent=2) + "\n")
    (out / "study.md").write_text(markdown(study))
    plot(study, out / "study.png")
    return out
