"""The outer loop of a run (:meth:`tdem.run.simulation.Simulation.run`): operations scheduled every
so many steps (a log line with progress, the guard against instability and leaks and the
settling check; a snapshot; a frame; a look at Ctrl-C and SIGTERM) between chunks of stepping,
and the run folder's writer. Insertion is the stepping's own (:meth:`Simulation.advance` stops at
each insertion time)."""
from __future__ import annotations

import datetime
import math
import signal
import sys
import threading
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from tdem.backend.runtime import usable_cpus
from tdem.case import resolved_toml
from tdem.render.scene import DrawnMesh, ParticleFrame, TypeTable, plane_in_box
from tdem.run.checkpoint import KeptState
from tdem.run.diagnostics import instability
from tdem.scene import fastest_possible_speed
from tdem.scene.schedule import OutputSchedule
from tdem.scene.settling import settled

if TYPE_CHECKING:
    from tdem.run.simulation import Simulation

# Size (width, height in px) of the frames written during a run (output.frame_interval).
IN_RUN_FRAME_SIZE = (1280, 720)
# Points at which the particle count still to come is sampled for the time-left estimate.
PROJECTION_SAMPLES = 64
# Longest chunk of steps between two checks of Ctrl-C / SIGTERM and of the progress line.
MAX_STEPS_PER_CHUNK = 2000
# The live progress line needs a terminal at least this wide; narrower (or none): plain lines.
MIN_PROGRESS_COLUMNS = 60
# Leak warnings printed per run; later leaks are counted in the log only.
MAX_LEAK_WARNINGS = 5
# A stream that needed more than this factor of count / rate delivered less than its stated rate
# (a schedule's rounding is one period in hundreds).
SLOW_STREAM_TOLERANCE = 1.02
# A first step faster than this (s) ran kernels compiled before in the same process (a study's
# second run); loading them from Taichi's offline cache alone takes longer.
COMPILED_FIRST_STEP_SECONDS = 0.1


@dataclass(frozen=True)
class Operation:
    """What a run does every ``every`` steps (0: never; ``at_end``: also after the last step):
    ``action()`` returns the status that ends the run ("settled", "unstable"), or None."""

    name: str
    every: int
    action: Callable[[], "str | None"]
    at_end: bool = False

    def next_step(self, step: int) -> float:
        """The first step after ``step`` at which it is due (a multiple of ``every``, so that a
        resumed run splits the steps exactly as the original did)."""
        return (step // self.every + 1) * self.every if self.every else math.inf

    def due(self, step: int, last_step: int) -> bool:
        return bool(self.every) and (step % self.every == 0 or (self.at_end and step == last_step))


# At least this share of a log interval's wall time is taken to be its particles' (time left).
MIN_PARTICLE_SHARE = 0.5


class RunCost:
    """Wall time of a run as a per-step cost (launches, host work) plus a per-particle-step cost,
    fitted by least squares (both ≥ 0) to the log intervals so far: a pour's early intervals
    with few particles measure the first, its later ones the second. Seconds."""

    def __init__(self):
        self.intervals: list[tuple[float, float, float]] = []  # (steps, particle-steps, wall s)

    def add(self, steps: int, particle_steps: int, wall_seconds: float):
        if steps > 0 and wall_seconds > 0.0:
            self.intervals.append((float(steps), float(particle_steps), float(wall_seconds)))

    def rates(self) -> tuple[float, float] | None:
        """(s per step, s per particle-step), None before the first interval."""
        if not self.intervals:
            return None
        steps, work, wall = (np.array(column) for column in zip(*self.intervals))
        # weights 1 / wall: each interval's relative error counts alike
        w = 1.0 / wall
        a11, a12, a22 = np.sum(w * steps * steps), np.sum(w * steps * work), np.sum(w * work * work)
        b1, b2 = np.sum(w * steps * wall), np.sum(w * work * wall)
        determinant = a11 * a22 - a12 * a12
        if determinant > 1e-9 * a11 * a22:
            per_step, per_particle_step = (b1 * a22 - b2 * a12) / determinant, (a11 * b2 - a12 * b1) / determinant
            if per_step >= 0.0 and per_particle_step >= 0.0:
                return float(per_step), float(per_particle_step)
        # one of the two is not measurable yet (or came out negative): the other alone
        only_work = b2 / a22 if a22 > 0 else math.inf
        only_steps = b1 / a11
        residual_work = np.sum(w * (wall - only_work * work) ** 2) if a22 > 0 else math.inf
        residual_steps = np.sum(w * (wall - only_steps * steps) ** 2)
        return (0.0, float(only_work)) if residual_work <= residual_steps else (float(only_steps), 0.0)

    def seconds(self, steps: float, particle_steps: float) -> float:
        """Wall time of ``steps`` steps holding ``particle_steps`` particle-steps: the fitted cost
        per step, and per particle-step the largest of the fitted one, the latest interval's
        (a pour's contacts, and so its cost per particle, grow as the bed forms) and
        :data:`MIN_PARTICLE_SHARE` of the latest interval's whole cost per particle-step (while a
        scene is small, per-step costs hide what its particles will cost)."""
        rates = self.rates()
        if rates is None:
            return float("nan")
        per_step, per_particle_step = rates
        steps_last, work_last, wall_last = self.intervals[-1]
        if work_last > 0:
            per_particle_step = max(per_particle_step, (wall_last - per_step * steps_last) / work_last,
                                    MIN_PARTICLE_SHARE * wall_last / work_last)
        return per_step * steps + per_particle_step * particle_steps


class RunLoop:
    """The outer loop of :meth:`Simulation.run`: schedule, writers, signals, guard."""

    def __init__(self, sim: "Simulation", out_dir, progress: bool, resuming: bool = False):
        from tdem.io.run_folder import RunWriter

        self.sim = sim
        case = sim.case
        if out_dir is None:
            stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
            out_dir = Path("runs") / f"{case.name}-{stamp}"
        self.out_dir = Path(out_dir)
        scene = sim.scene
        self.resuming = resuming
        schedule = OutputSchedule.of(case, sim.time_step)
        self.total_steps = schedule.total_steps
        self.snapshot_every, self.frame_every, self.log_every = (schedule.snapshot_every, schedule.frame_every,
                                                                 schedule.log_every)
        n_snapshots = (self.total_steps // self.snapshot_every if self.snapshot_every else 0) + 2  # + first, final
        _check_disk_space(self.out_dir, n_snapshots, sim.state.capacity)
        if resuming:
            self.writer = RunWriter.append(self.out_dir, resolved_toml(case))
        else:
            self.writer = RunWriter(self.out_dir, case.name, resolved_toml(case), scene.type_names,
                                    2.0 * scene.type_radius_max, scene.type_density,
                                    {mesh.name: (mesh.vertices, mesh.faces) for mesh in case.mesh_walls})
            # what the kernels were compiled with, e.g. "normal:hertz, tangential:history:rescale"
            self.writer.h5.attrs["contact_slots"] = ", ".join(sim.slots.compiled)
            self.writer.h5.attrs["cohesion_reach_m"] = float(sim.slots.reach)
        self.frames = None  # the in-run frame writer, made at the first frame
        self.progress = progress
        self.last_logged_step = sim.step_count
        self.last_logged_wall = 0.0
        self.cost = RunCost()  # wall time per step and per particle-step, measured (for time left)
        self.bar = None  # the live progress line on a terminal
        self.stop_reason = None
        self.stop_signal = None  # the signal's name when Ctrl-C or SIGTERM ended the run
        self.last_good = None  # (time, step) of the last state checked sound, kept on the device:
        self.kept = KeptState()  # the snapshot an unstable run ends with
        self.cpus = usable_cpus()  # the CPUs the process may use (affinity, cgroup quota), as the log says
        # speeds beyond this mean energy is being created (simulation.max_speed_ratio)
        self.speed_limit = case.simulation["max_speed_ratio"] * fastest_possible_speed(case, sim.scene)
        self.leaks_reported = 0
        self.leak_warnings = 0
        self.inserted_at_last_log: dict[int, tuple[int, int]] = {}  # per stream: (inserted, skipped)
        self.blocked_streams: set[int] = set()  # streams warned about

    def _request_stop(self, signum, frame):
        self.stop_signal = signal.Signals(signum).name
        self.stop_reason = f"interrupted by {self.stop_signal}"

    def _log(self, wall_start):
        sim = self.sim
        measures = sim.log_measures()  # one launch: no array is copied to write a record
        record = {
            "time": sim.time, "step": sim.step_count, "particles": sim.n_particles,
            "kinetic_energy": measures["kinetic_energy"], "max_overlap_ratio": measures["max_overlap_ratio"],
            "removed": len(sim.removed), "wall_seconds": _time.perf_counter() - wall_start,
            "rebuilds": sim.neighbors.rebuilds, "stepping": sim.stepping_now, "cpus": self.cpus,
        }
        record["slow_fraction"], record["max_speed"] = measures["slow_fraction"], measures["max_speed"]
        record["leaked"] = len(sim.removed) + measures["behind_plane_walls"]
        if sim.inserter is not None:
            record["inserted"] = sum(stream.inserted for stream in sim.inserter.streams)
            record["insertion_deficit"] = sim.inserter.deficit
            self._warn_about_blocked_streams(record["time"])
        self.writer.log_line(record)
        steps = record["step"] - self.last_logged_step
        wall = record["wall_seconds"] - self.last_logged_wall
        if not self.cost.intervals and sim.first_step_seconds:  # the first step compiled the kernels
            wall -= sim.first_step_seconds
        self.cost.add(steps, record["particles"] * steps, wall)
        self.last_logged_step, self.last_logged_wall = record["step"], record["wall_seconds"]
        return record

    def _report_slow_streams(self):
        """After the run: each stream that took longer than its count and stated rate allow (a
        crowded region), with the rate it delivered — which sets the order the sizes arrive in."""
        for index, stream in enumerate(self.sim.inserter.streams if self.sim.inserter else ()):
            delivered = stream.delivered_rate()
            if delivered is not None and delivered < stream.rate / SLOW_STREAM_TOLERANCE:
                rule = "made up as room came" if stream.make_up else "skipped"
                print(f"note: insertion stream #{index + 1} ({self.sim.scene.type_names[stream.type_index]}) "
                      f"delivered {delivered:.4g} /s of its stated {stream.rate:.4g} /s: its region is crowded "
                      f"(what found no room was {rule}: [[insertion]].shortfall; the guide's "
                      "'Insertion'); enlarge the region or give a larger insertion speed for the stated rate",
                      file=sys.stderr)

    def _warn_about_blocked_streams(self, time: float):
        """Once per insertion stream: a warning when it placed none of the particles it owed over
        a whole log interval — its region is full or blocked by a wall (the run goes on trying)."""
        for index, stream in enumerate(self.sim.inserter.streams):
            before = self.inserted_at_last_log.get(index)
            self.inserted_at_last_log[index] = (stream.inserted, stream.skipped)
            # owed now ("make_up"), or more left out since the last log line ("skip")
            short = stream.deficit or (before is not None and stream.skipped > before[1])
            if short and before is not None and before[0] == stream.inserted and index not in self.blocked_streams:
                self.blocked_streams.add(index)
                print(f"warning: insertion stream #{index + 1} ({self.sim.scene.type_names[stream.type_index]}) "
                      + (f"placed none of the {stream.deficit} particles it owes by t = {time:.6g} s" if stream.make_up
                         else f"placed none of its particles over the last log interval to t = {time:.6g} s "
                         f"({stream.skipped} skipped so far)") + ": its region "
                      "is full or blocked by a wall. The run goes on trying; enlarge [[insertion]].region "
                      "or lower its rate", file=sys.stderr, flush=True)

    def _projected_particles(self, time: float) -> int:
        """Particles expected in the domain at ``time`` (s): those there now plus what the
        insertion streams still owe by then (removals are not foreseen)."""
        sim = self.sim
        if sim.inserter is None:
            return sim.n_particles
        return sim.n_particles + sum(max(0, stream.owed(time) - stream.inserted)
                                     for stream in sim.inserter.streams)

    def _seconds_left(self, record) -> float:
        """Wall time to ``duration``: the measured cost per step and per particle-step
        (:class:`RunCost`) applied to the steps and particle-steps still to come — the particle
        count following the insertion streams' schedule, so a pour that is filling up is
        neither taken for its cheap first steps nor for its costly last ones."""
        dt = self.sim.time_step
        steps_left = self.total_steps - record["step"]
        samples = min(steps_left, PROJECTION_SAMPLES)
        if samples <= 0:
            return 0.0
        work_left = sum(max(self._projected_particles(record["time"] + (k + 0.5) * steps_left / samples * dt), 1)
                        for k in range(samples)) * steps_left / samples
        return self.cost.seconds(steps_left, work_left)

    def _print_progress(self, record):
        if not self.progress:
            return
        left = self._seconds_left(record)
        bound = "<=" if self.sim.case.simulation["stop_when_settled"] else "~"
        duration = self.sim.case.simulation["duration"]
        quantities = (f"particles {record['particles']}  KE {record['kinetic_energy']:.3e} J  "
                      f"max overlap {100 * record['max_overlap_ratio']:.3f} % d")
        left_text = f"left {bound} {format_seconds(left)}"
        if self.bar is None and _terminal_columns() >= MIN_PROGRESS_COLUMNS:
            # a terminal: one live line (tqdm); logs and pipes get the plain lines below
            from tqdm import tqdm

            self.bar = tqdm(total=self.total_steps, initial=record["step"], unit="step", file=sys.stderr,
                            dynamic_ncols=True, bar_format="{percentage:3.0f}% |{bar:16}| t = {desc}")
        if self.bar is not None:
            self.bar.n = record["step"]
            self.bar.set_description_str(f"{record['time']:.4g} / {duration:.4g} s  {quantities}  {left_text}")
            return
        print(f"t = {record['time']:.4g} / {duration:.4g} s  step {record['step']}  {quantities}  "
              f"wall {record['wall_seconds']:.1f} s  {left_text}", file=sys.stderr, flush=True)

    def execute(self) -> Path:
        sim, writer = self.sim, self.writer
        handlers = {}
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                handlers[signum] = signal.signal(signum, self._request_stop)
        wall_start = _time.perf_counter()
        status = "failed"  # unless the loop below ends normally
        try:
            if self.snapshot_every and not self.resuming:
                writer.snapshot(sim.time, sim.step_count, sim.snapshot_data())
            self._keep_good_state()
            self._print_progress(self._log(wall_start))
            status = self._loop(wall_start)
        except OSError as error:  # a full disk or a vanished folder: keep what is written
            status = "write failed"
            self.stop_reason = (f"writing the run folder {self.out_dir} failed ({error}); the snapshots "
                                "written before are intact: free space (or fix the folder) and go on with "
                                f"`tdem simulate --resume {self.out_dir}`")
        finally:
            # an unstable run keeps its last good state; any other end keeps the current one
            final = ((*self.last_good, self.kept.snapshot_data(sim)) if status == "unstable"
                     else (sim.time, sim.step_count, sim.snapshot_data()))
            try:
                writer.final(*final, {"status": status, "removed": len(sim.removed),
                                      "neighbor_rebuilds": sim.neighbors.rebuilds,
                                      "insertion_deficit": sim.inserter.deficit if sim.inserter else 0,
                                      "leaked": self.leaks_reported, **sim.start_up_seconds(),
                                      **({"stopped_by": self.stop_signal} if status == "interrupted" else {})})
                if sim.removed:
                    writer.log_line({"removed_particles": sim.removed})
            except OSError:
                if status != "write failed":
                    raise
            finally:
                writer.close()
                if self.bar is not None:
                    self.bar.close()
                for signum, handler in handlers.items():
                    signal.signal(signum, handler)
        if self.progress:
            print(f"{status}: {sim.step_count} steps, t = {sim.time:.4g} s, {sim.n_particles} particles, "
                  f"{len(sim.removed)} removed, {sim.neighbors.rebuilds} neighbour rebuilds, "
                  f"wall {_time.perf_counter() - wall_start:.1f} s -> {self.out_dir}", file=sys.stderr)
            self._report_slow_streams()
            start_up = sim.start_up_seconds()
            first_step = start_up.get("first_step_seconds", 0.0)
            why = ("mostly compiling kernels; Taichi's offline cache in ~/.cache/taichi makes the next "
                   "start of this scene faster" if first_step > COMPILED_FIRST_STEP_SECONDS
                   else "the kernels were compiled earlier in this process")
            print(f"start-up: set-up {start_up['setup_seconds']:.1f} s, first step {first_step:.1f} s ({why})",
                  file=sys.stderr)
        if status == "unstable":
            raise RuntimeError(self.stop_reason)
        if status == "write failed":
            raise OSError(self.stop_reason)
        return self.out_dir

    def operations(self, wall_start) -> tuple[Operation, ...]:
        """The run's schedule, in the order operations due at the same step are done."""
        return (Operation("log, guard and settling check", self.log_every, lambda: self._check(wall_start),
                          at_end=True),
                Operation("snapshot", self.snapshot_every, self._snapshot),
                Operation("frame", self.frame_every, self._write_frame),
                # a look at Ctrl-C / SIGTERM (the loop's own test) at least this often
                Operation("signals", MAX_STEPS_PER_CHUNK, lambda: None))

    def _loop(self, wall_start) -> str:
        """Step to the end; returns the status: completed, settled, interrupted or unstable."""
        sim = self.sim
        operations = self.operations(wall_start)
        while sim.step_count < self.total_steps:
            if self.stop_reason is not None:
                return "interrupted"
            target = min([self.total_steps] + [operation.next_step(sim.step_count) for operation in operations])
            sim.advance(int(target) - sim.step_count)
            for operation in operations:
                if operation.due(sim.step_count, self.total_steps):
                    status = operation.action()
                    if status is not None:
                        return status
        return "completed"

    def _check(self, wall_start) -> str | None:
        """A log line and the progress line; "unstable" on a diagnosis (kept in stop_reason),
        "settled" when the bed has settled and stopping then is asked for."""
        sim = self.sim
        record = self._log(wall_start)
        problem = instability(sim, record, self.speed_limit) or self._leak(record)
        if problem:
            self.stop_reason = problem
            return "unstable"
        self._keep_good_state()
        self._print_progress(record)
        if (sim.case.simulation["stop_when_settled"] and (sim.inserter is None or sim.inserter.finished)
                and settled(record["slow_fraction"], record["max_speed"])):
            return "settled"
        return None

    def _keep_good_state(self) -> None:
        sim = self.sim
        self.kept.keep(sim)
        self.last_good = (sim.time, sim.step_count)

    def _snapshot(self) -> None:
        sim = self.sim
        self.writer.snapshot(sim.time, sim.step_count, sim.snapshot_data())

    def _leak(self, record) -> str | None:
        """Particles that left the domain or lie behind a plane wall: a warning the first time
        their number grows (a diagnosis of the first), and with ``simulation.leaks = "error"``
        the reason to stop; None otherwise."""
        if record["leaked"] <= self.leaks_reported:
            return None
        self.leaks_reported = record["leaked"]
        message = f"{record['leaked']} particles leaked by t = {record['time']:.6g} s: {self.sim.describe_leak()}"
        if self.sim.case.simulation["leaks"] == "error":
            return message + ' (simulation.leaks = "error" stops the run)'
        self.leak_warnings += 1
        if self.leak_warnings <= MAX_LEAK_WARNINGS:
            more = ("; further leaks are only counted (log.jsonl: leaked)"
                    if self.leak_warnings == MAX_LEAK_WARNINGS else "")
            print(f"warning: {message}{more}", file=sys.stderr, flush=True)
        return None

    def _write_frame(self) -> None:
        """``output.frame_interval``: a PNG of the scene (view ``iso``) in ``frames/iso/``,
        named by step, rendered from the state in memory (no snapshot needed)."""
        import imageio.v3 as imageio

        from tdem.io.packing import periodic_box_from_case  # here: h5py is not needed to step
        from tdem.render.frames import FrameRenderer

        sim = self.sim
        if self.frames is None:
            case, scene = sim.case, sim.scene
            low, high = case.simulation["domain_min"], case.simulation["domain_max"]
            walls = [DrawnMesh(mesh.name, mesh.vertices, mesh.faces) for mesh in case.mesh_walls]
            walls += [cut for cut in (plane_in_box(wall.point, wall.normal, low, high) for wall in case.plane_walls)
                      if cut is not None]
            types = TypeTable(tuple(scene.type_names), tuple(2.0 * scene.type_radius_max),
                              tuple(2.0 * scene.type_radius))
            renderer = FrameRenderer(walls, view="iso", size=IN_RUN_FRAME_SIZE, types=types,
                                     particle_bounds=(np.asarray(low), np.asarray(high)), title=case.name,
                                     periodic=periodic_box_from_case(case.resolved))
            folder = self.out_dir / "frames" / "iso"
            folder.mkdir(parents=True, exist_ok=True)
            self.frames = (renderer, folder)
        renderer, folder = self.frames
        data = sim.particles(["position", "radius", "velocity", "particle_type", "particle_id"])
        data = {"position": data["position"], "radius": data["radius"], "velocity": data["velocity"],
                "type": data["particle_type"], "id": data["particle_id"], "time": sim.time, "step": sim.step_count}
        imageio.imwrite(folder / f"{sim.step_count:09d}.png", renderer.render(ParticleFrame.from_data(data)))


# Bytes a particle takes in one snapshot (id, type, radius, position, velocity, angular velocity
# and the contact histories of a resumable state, ~20 doubles), rounded up, and a margin.
SNAPSHOT_BYTES_PER_PARTICLE = 256
DISK_MARGIN_BYTES = 50e6


def _check_disk_space(out_dir: Path, n_snapshots: int, n_particles: int):
    """Refuse to start a run whose snapshots cannot fit on the disk of ``out_dir``."""
    import shutil

    folder = Path(out_dir).absolute()
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise OSError(f"cannot make the run folder {out_dir}: {folder} is a file")
    need = n_snapshots * n_particles * SNAPSHOT_BYTES_PER_PARTICLE + DISK_MARGIN_BYTES
    free = shutil.disk_usage(folder).free
    if need > free:
        raise OSError(f"the run needs about {need / 1e9:.3g} GB for {n_snapshots} snapshots of up to "
                      f"{n_particles} particles, and {folder} has {free / 1e9:.3g} GB free: free space, "
                      "choose another --out, or raise output.snapshot_interval")


def _terminal_columns() -> int:
    """Columns of the terminal stderr writes to; 0 for a file, a pipe or a terminal of unknown size."""
    import os

    try:
        return os.get_terminal_size(sys.stderr.fileno()).columns if sys.stderr.isatty() else 0
    except (OSError, ValueError, AttributeError):
        return 0


def format_seconds(seconds: float) -> str:
    """A wall time for a person: seconds, minutes or hours (``?`` when not known)."""
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


