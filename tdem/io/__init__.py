"""The file formats, one owner each.

Modules:

- :mod:`~tdem.io.run_folder` — ``run.h5`` (snapshots, types, walls, the resolved case): the writer
  and every reader, the compact final state a published run keeps;
- :mod:`~tdem.io.records` — ``log.jsonl`` and the JSON and TOML files of runs and studies;
- :mod:`~tdem.io.run_lock` — ``lock.json``: who runs a run folder;
- :mod:`~tdem.io.packing` — a run's final packing, types, walls and case as analysis and the
  renderer read them;
- :mod:`~tdem.io.liggghts_export` (with :mod:`~tdem.io.liggghts_dialect`, what LIGGGHTS can
  express), :mod:`~tdem.io.liggghts_dump`, :mod:`~tdem.io.liggghts_import` — LIGGGHTS' decks,
  dumps and meshes (its STL through :mod:`tdem.geometry.stl`).
"""
