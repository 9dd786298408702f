"""The thesis' published values (shared/reference/thesis_tables.json, shipped as a copy in this
package) and how they map onto keys of ``analysis.json``."""
from __future__ import annotations

import json
from pathlib import Path

from tdem.case import QUICK_NAME_SUFFIX

PACKAGED_THESIS_TABLES = Path(__file__).with_name("thesis_tables.json")

# thesis key -> (label, path in analysis.json with "large"/"small" standing for the largest/smallest type)
MODEL_QUANTITIES = [
    ("cn_all", "CN all", ("coordination", "all")),
    ("cn_large", "CN large", ("coordination", "large")),
    ("cn_small", "CN small", ("coordination", "small")),
    ("cn_large_large", "CN large-large", ("coordination", "large-large")),
    ("cn_small_small", "CN small-small", ("coordination", "small-small")),
    ("mean_z_small_m", "mean z small (m)", ("mean_vertical_position_m", "small")),
    ("global_packing_density", "global φ", ("packing_density", "global")),
    ("control_volume", "control volume (m³)", ("packing_density", "control_volume_m3")),
    ("local_pd_all", "local φ all", ("local_packing_density", "all")),
    ("local_pd_large", "local φ large", ("local_packing_density", "large")),
    ("local_pd_small", "local φ small", ("local_packing_density", "small")),
    ("mean_radical_cell_volume", "mean cell volume (m³)", ("local_packing_density", "mean_cell_volume_m3")),
]
ZHANG_QUANTITIES = [
    ("packing_density", "global φ", ("packing_density", "global")),
    ("mean_coordination", "mean CN", ("coordination", "all")),
]


def load_thesis_tables(path: str | Path | None = None) -> dict:
    """Read the thesis tables JSON (default: the copy shipped inside the package)."""
    with open(path or PACKAGED_THESIS_TABLES, encoding="utf-8") as f:
        return json.load(f)


def thesis_model_key(case_name: str) -> str | None:
    """"model_A" (or its quick preset "model_A_quick") -> "A", "zhang2001" -> "zhang2001",
    anything else -> None."""
    name = case_name.strip()
    if name.lower().endswith(QUICK_NAME_SUFFIX):
        name = name[: -len(QUICK_NAME_SUFFIX)]
    if name.lower().startswith("model_") and len(name) == 7 and name[-1].upper() in "ABCDEF":
        return name[-1].upper()
    if name.lower().startswith("zhang"):
        return "zhang2001"
    return None


def size_aliases(type_diameters: dict[str, float]) -> dict[str, str]:
    """Map the thesis' "large"/"small" to this run's largest and smallest type names."""
    if not type_diameters:
        return {}
    ordered = sorted(type_diameters, key=type_diameters.get)
    return {"large": ordered[-1], "small": ordered[0]}


def lookup(analysis: dict, path: tuple[str, ...], aliases: dict[str, str]):
    """A value of ``analysis`` by (section, …, key), "large"/"small" in the key translated to
    type names."""
    *sections, key = path
    table = analysis
    for section in sections:
        table = table.get(section, {}) if isinstance(table, dict) else {}
    value = table.get("-".join(aliases.get(p, p) for p in key.split("-"))) if isinstance(table, dict) else None
    return value if isinstance(value, (int, float)) else None


def thesis_rows(case_name: str, analysis: dict, tables: dict) -> list[tuple[str, object, object, str]]:
    """(label, ours, thesis, note) rows for a thesis case; empty for other cases."""
    key = thesis_model_key(case_name)
    diameters = {n: d for n, d in analysis.get("type_diameter_m", {}).items()}
    aliases = size_aliases(diameters)
    rows = []
    if key == "zhang2001":
        t1 = tables["table1_zhang2001_validation"]
        for tkey, label, path in ZHANG_QUANTITIES:
            ours = lookup(analysis, path, aliases)
            rows.append((label + " (contact 1.00 d)", ours, t1["thesis_liggghts"][tkey], "thesis, LIGGGHTS"))
        zhang_cn = analysis.get("coordination_zhang_tolerance", {}).get("all")
        rows.append(("mean CN (contact 1.01 d)", zhang_cn, t1["zhang2001"]["mean_coordination"], "Zhang et al. (2001)"))
        rows.append(("global φ", lookup(analysis, ZHANG_QUANTITIES[0][2], aliases),
                     t1["zhang2001"]["packing_density"], "Zhang et al. (2001)"))
    elif key is not None:
        model = tables["models"][key]
        for tkey, label, path in MODEL_QUANTITIES:
            note = "units as printed; compare ratios" if tkey in ("control_volume", "mean_radical_cell_volume") else ""
            rows.append((label, lookup(analysis, path, aliases), model[tkey], note))
    return rows
