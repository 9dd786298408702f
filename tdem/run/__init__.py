"""One run: a scene stepped to its end, written into its run folder.

Modules:

- :mod:`~tdem.run.simulation` — :class:`~tdem.run.simulation.Simulation`, a scene ready to step
  (the wiring of a case into an engine, the stepping between insertions), :func:`simulate`,
  :func:`resume`;
- :mod:`~tdem.run.loop` — the run as operations scheduled every so many steps (log record and
  guard, snapshot, frame, a look at the signals) that take the simulation as an argument; the
  time left (:class:`~tdem.run.loop.RunCost`) and the progress line;
- :mod:`~tdem.run.stepping_path` — which way the steps run (one thread or all), forced or timed on
  the run's own steps;
- :mod:`~tdem.run.checkpoint` — a simulation's state with every contact history, and the restore
  that continues from it bit for bit;
- :mod:`~tdem.run.diagnostics` — what went wrong (a leak, an unstable state) and what to change.
"""
