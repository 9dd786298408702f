"""How a run's output falls on its steps: the steps of ``simulation.duration`` and the steps
between snapshots, log records and frames (``[output]``), read once from the case for the run
loop (:mod:`tdem.run.loop`) and the LIGGGHTS deck (:mod:`tdem.io.liggghts_export`) alike."""
from __future__ import annotations

from dataclasses import dataclass

from tdem.case import CaseSpec
from tdem.scene.timestep import steps_for_duration

# Log records per run when output.log_interval = "auto".
DEFAULT_LOG_LINES = 100


def _every(interval_s: float, time_step_s: float) -> int:
    """Steps between two events ``interval_s`` (s) apart; 0 (never) for an interval of 0."""
    return max(1, int(round(interval_s / time_step_s))) if interval_s > 0 else 0


@dataclass(frozen=True)
class OutputSchedule:
    """Steps of a run: the time step (s), the steps of the whole run, and the steps between
    snapshots and between frames (0: none) and between log records."""

    time_step: float
    total_steps: int
    snapshot_every: int
    frame_every: int
    log_every: int

    @classmethod
    def of(cls, case: CaseSpec, time_step: float) -> "OutputSchedule":
        total_steps = steps_for_duration(case.simulation["duration"], time_step)
        log_interval = case.output["log_interval"]
        log_every = (max(1, total_steps // DEFAULT_LOG_LINES) if log_interval == "auto"
                     else _every(log_interval, time_step))  # log_interval > 0 (the schema)
        return cls(time_step, total_steps, _every(case.output["snapshot_interval"], time_step),
                   _every(case.output["frame_interval"], time_step), log_every)
