"""What a published study keeps of each of its runs (``--publish``, what ``docs/reproduce/`` and
``docs/`` sweeps hold): enough to rebuild its summary from the copies alone — the resolved case,
the analysis, the report, the log for the cost — and ``final.npz`` to look at the bed."""
from __future__ import annotations

import shutil
from pathlib import Path

from tdem.io.run_folder import write_compact_final

PUBLISHED_FILES = ("case.toml", "analysis.json", "report.md", "log.jsonl")


def copy_run(run_dir: Path, copy: Path) -> Path:
    """The compact copy of the run folder ``run_dir`` in ``copy``: :data:`PUBLISHED_FILES` and
    ``final.npz`` (written from ``run.h5``, or the one a copy holds). A copy already there is
    replaced file by file."""
    run_dir, copy = Path(run_dir), Path(copy)
    copy.mkdir(parents=True, exist_ok=True)
    for name in PUBLISHED_FILES:
        if (run_dir / name).is_file():
            shutil.copy2(run_dir / name, copy / name)
    if (run_dir / "run.h5").is_file():
        write_compact_final(run_dir, copy / "final.npz")
    elif (run_dir / "final.npz").is_file() and run_dir.resolve() != copy.resolve():
        shutil.copy2(run_dir / "final.npz", copy / "final.npz")
    return copy
