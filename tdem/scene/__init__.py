"""The scene: a validated case converted once into what the engine is fed, and what a run is
measured against.

Modules:

- :mod:`~tdem.scene.build` — :func:`build_scene`: the pair tables per pair of particle types and
  per (wall, type), the compiled contact slots, the initial particles (:class:`Scene`);
- :mod:`~tdem.scene.timestep` — the time step beside the Rayleigh and contact times; the steps a
  duration takes;
- :mod:`~tdem.scene.bounds` — the largest impact speed to expect, the fastest a particle can
  move, the energy non-contact forces can supply;
- :mod:`~tdem.scene.schedule` — the steps between snapshots, log records and frames;
- :mod:`~tdem.scene.settling` — when a bed counts as settled;
- :mod:`~tdem.scene.insertion` — the insertion streams and where their particles find room.
"""
from tdem.scene.bounds import expected_impact_speed, fastest_possible_speed
from tdem.scene.build import PairTable, Scene, build_scene
from tdem.scene.timestep import TimeStep, steps_for_duration, steps_to_reach

__all__ = ["PairTable", "Scene", "TimeStep", "build_scene", "expected_impact_speed", "fastest_possible_speed",
           "steps_for_duration", "steps_to_reach"]
