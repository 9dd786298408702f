"""``compare_runs``: one markdown table across runs (e.g. Models A–F) beside the thesis' Tables 2–4, 13–14."""
from __future__ import annotations

import json
from pathlib import Path

from .report import fmt, markdown_table
from .thesis import MODEL_QUANTITIES, load_thesis_tables, lookup, size_aliases, thesis_model_key


def load_analysis(run_dir: Path, recompute: bool = False) -> dict:
    path = Path(run_dir) / "analysis.json"
    if recompute or not path.exists():
        from .analyze import analyze_run
        return analyze_run(run_dir)
    return json.loads(path.read_text(encoding="utf-8"))


def compare_runs(run_dirs, thesis_tables: str | Path | None = None, recompute: bool = False) -> str:
    """A markdown table, one row per run, one column per quantity, "ours (thesis)" where the run is a
    thesis model; runs without ``analysis.json`` (or all with ``recompute``) are analysed first."""
    tables = load_thesis_tables(thesis_tables)
    header = ["run", "case"] + [label for _, label, _ in MODEL_QUANTITIES]
    rows = []
    for run_dir in run_dirs:
        analysis = load_analysis(Path(run_dir), recompute)
        aliases = size_aliases(analysis.get("type_diameter_m", {}))
        key = thesis_model_key(analysis.get("case_name", ""))
        model = tables["models"].get(key) if key else None
        cells = [Path(run_dir).name, analysis.get("case_name", "")]
        for tkey, _, path in MODEL_QUANTITIES:
            ours = fmt(lookup(analysis, path, aliases))
            cells.append(f"{ours} ({fmt(model[tkey])})" if model else ours)
        rows.append(cells)
    note = ("Values in parentheses: the thesis (LIGGGHTS), Tables 2, 3, 4, 13, 14. Its control and cell "
            "volumes are in units inconsistent with the particle sizes: compare them as ratios.")
    return markdown_table(header, rows) + "\n\n" + note + "\n"
