"""Many runs: the studies above the runs, on this machine or on a Dask cluster.

Modules:

- :mod:`~tdem.study.runs` — a study's jobs (scene × value × seed), their resolved cases written
  before any run starts, each run made, resumed or skipped once;
- :mod:`~tdem.study.cluster` — the runs as Dask tasks (``LocalCluster``, a scheduler,
  dask-jobqueue for SLURM and PBS);
- :mod:`~tdem.study.rows` — the one scanner of a study's finished runs, a run's row (seed, cost,
  reported quantities) and the seed statistics at one value;
- :mod:`~tdem.study.sweep` — ``tdem study sweep``: a case key over scenes × values × seeds, its
  changes and the thesis' conclusions at each value;
- :mod:`~tdem.study.reproduce` — ``tdem reproduce``: the thesis' study (the sweep of no key);
- :mod:`~tdem.study.stiffness` — error against run time (``tdem study stiffness``, a sweep of a
  numerical setting) and the fastest setting within the seed spread;
- :mod:`~tdem.study.timestep` — ``tdem study timestep``: the verification scenes' error against the
  time step;
- :mod:`~tdem.study.verification` — the verification scenes with known answers (impacts, incline);
- :mod:`~tdem.study.publish` — what a published study keeps of each run;
- :mod:`~tdem.study.report` — the one report writer: ``study.json``, ``study.md``, the plots.
"""
