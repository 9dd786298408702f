"""A run: the scene's state plus an ordered list of operations, each on its own interval.

Every step: integrate (kick + drift) → neighbour rebuild when a particle moved more than half
the skin (this also removes particles that left the domain and re-sorts the rest by cell) →
contact forces. Between chunks of steps: log line, progress, snapshot, settling check. No Python
runs per particle; per step the host launches two kernels and reads one flag.
"""
from __future__ import annotations

import datetime
import json
import math
import signal
import sys
import threading
import time as _time
import weakref
from pathlib import Path

import numpy as np

from .case import CaseSpec, resolved_toml
from .model import Model, build_model, fastest_possible_speed
from .io.run_folder import latest_state, read_snapshot  # noqa: F401  (part of the API here)
from .runtime import ensure_taichi, on_gpu

# Settling criterion (stop_when_settled): the bed counts as settled when at least
# SETTLED_FRACTION of the particles move slower than SETTLED_SPEED and none faster than
# SETTLED_MAX_SPEED. A fraction, not "all", so that a few rattlers cannot keep a run going
# (models.md); the cap, so that a straggler still rolling down a ramp or falling into the bed
# (seen in Model F: a large sphere held behind the semicircle reached the container 0.7 s after
# the rest had come to rest) is waited for.
SETTLED_SPEED = 0.01  # m/s
SETTLED_FRACTION = 0.995
SETTLED_MAX_SPEED = 0.1  # m/s
# Log lines per run when output.log_interval = "auto".
DEFAULT_LOG_LINES = 100
# Size (width, height in px) of the frames written during a run (output.frame_interval).
IN_RUN_FRAME_SIZE = (1280, 720)
# Points at which the particle count still to come is sampled for the time-left estimate.
PROJECTION_SAMPLES = 64
# Longest chunk of steps between two checks of Ctrl-C / SIGTERM and of the progress line.
MAX_STEPS_PER_CHUNK = 2000
# Below this many particles a run uses one thread and many steps per kernel launch: a parallel
# kernel launch costs ~80 µs on the 2-core reference machine, more than the work it splits.
SERIAL_BELOW_PARTICLES = 1000
# On a GPU one thread is far slower than a CPU core: only tiny scenes take the serial path there.
SERIAL_BELOW_PARTICLES_GPU = 64
# A leaked particle that moved more than this fraction of its radius per step may have jumped a
# wall between two steps (the diagnosis then blames the step).
TUNNELLING_TRAVEL_RATIO = 0.5
# Leak warnings printed per run; later leaks are counted in the log only.
MAX_LEAK_WARNINGS = 5


class Simulation:
    """One scene, built from a validated case, ready to step.

    >>> sim = Simulation(load_case("cases/examples/box_drop.toml"))
    >>> sim.advance(100)          # 100 time steps
    >>> sim.particles()["position"]
    """

    def __init__(self, case: CaseSpec):
        setup_start = _time.perf_counter()
        ensure_taichi()
        from .engine import pool
        from .engine.forces import ContactForces, compile_key
        from .engine.integrate import Stepper
        from .engine.neighbors import NeighborList, bin_triangles, cell_grid
        from .engine.scene_data import scene_values
        from .engine.state import ParticleState
        from .engine.walls import PlaneWalls, TriangleWalls
        from .insertion import Inserter

        self.case = case
        self.model: Model = build_model(case)
        model = self.model
        self.slots = model.slots
        self.time_step = model.step.time_step
        n_initial = len(model.initial_position)
        capacity = max(n_initial + sum(insertion.count for insertion in case.insertions), 1)
        # pairs are listed out to the reach of any cohesion plus the motion skin
        skin = model.skin + self.slots.reach
        max_radius = float(model.type_radius.max())
        cell_size, dims = cell_grid(model.domain_min, model.domain_max, max_radius, skin)
        self.walls = PlaneWalls(model.wall_points, model.wall_normals)
        self.triangles = TriangleWalls(case.mesh_walls, first_wall_index=model.n_plane_walls)
        bins = (bin_triangles(self.triangles.corners, model.domain_min, dims, cell_size, max_radius + skin)
                if self.triangles.n else None)
        need = pool.Capacity(particles=capacity, cells=int(np.prod(dims)), triangles=max(self.triangles.n, 1),
                             cell_triangle_entries=len(bins[1]) if bins else 1,
                             planes=max(model.n_plane_walls, 1),
                             wall_kinds=max(model.wall_pairs.effective_radius.shape[0], 1),
                             particle_kinds=max(len(model.type_radius), 1))
        # the fields and compiled kernels of an earlier scene of the same physics, if one is free
        self.engine = engine = pool.acquire(compile_key(self.slots, self.triangles.n > 0), need)
        weakref.finalize(self, pool.release, engine)
        real, integer = scene_values(self.time_step, model.gravity, model.skin, self.slots.reach, model.domain_min,
                                     cell_size, model.domain_max, dims, model.n_plane_walls)
        engine.scene_real.from_numpy(real)
        engine.scene_int.from_numpy(integer)
        self.state = ParticleState(engine, capacity, model.n_plane_walls)
        if n_initial:
            radius = model.type_radius[model.initial_type]
            mass = model.type_mass[model.initial_type]
            self.state.add(model.initial_type, model.initial_position, model.initial_velocity,
                           model.initial_angular_velocity, radius, mass)
        self.neighbors = NeighborList(engine, capacity, model.domain_min, model.domain_max, cell_size, dims, skin, bins,
                                      self.triangles.n)
        self.forces = ContactForces(self.slots, model.type_pairs, model.wall_pairs, self.walls, self.triangles, engine)
        self.stepper = Stepper(engine, self.neighbors)
        self.inserter = Inserter(model, self.triangles.corners if self.triangles.n else None) \
            if case.insertions else None
        self.step_count = 0
        self.removed: list[dict] = []  # one record per particle that left the domain
        self._rebuild(first=True)
        # the set-up force pass does not advance the springs (LIGGGHTS' setup: shearupdate = 0)
        self._compute_forces(spring_time_step=0.0)
        # wall time of the set-up and of the first step, s: mostly compiling the kernels (or
        # loading them from Taichi's offline cache, ~/.cache/taichi, on later runs)
        self.setup_seconds = _time.perf_counter() - setup_start
        self.first_step_seconds = None

    # ------------------------------------------------------------------ stepping
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.step_count * self.time_step

    @property
    def n_particles(self) -> int:
        return self.state.count

    def rebuild_neighbors(self):
        """Rebuild the neighbour list now (it also rebuilds by itself when needed). Forces are
        not recomputed: the force pass integrates the tangential histories, so it runs exactly
        once per step; the rebuild carries forces and histories over to the new order."""
        self._rebuild()

    def _rebuild(self, first: bool = False):
        removed = self.neighbors.rebuild(self.state, first=first, triangles=self.triangles,
                                         serial=self.serial)
        if removed is not None:
            for index in range(len(removed["id"])):
                self.removed.append({
                    "id": int(removed["id"][index]), "time": self.time,
                    "position": removed["position"][index].tolist(),
                    "velocity": removed["velocity"][index].tolist()})

    @property
    def serial(self) -> bool:
        """Small scenes run on one thread, many steps per kernel launch."""
        return self.state.count < (SERIAL_BELOW_PARTICLES_GPU if on_gpu() else SERIAL_BELOW_PARTICLES)

    def _compute_forces(self, spring_time_step: float | None = None):
        """The force pass; the springs advance by ``spring_time_step`` (s; default the step)."""
        self.stepper.forces_only(self.state.count,
                                 self.time_step if spring_time_step is None else spring_time_step, self.serial)

    def advance(self, n_steps: int):
        """Advance ``n_steps`` time steps, inserting particles as they fall due; afterwards
        velocities are at the full step."""
        end = self.step_count + n_steps
        while self.step_count < end:
            stop = end
            due_time = self.inserter.next_time() if self.inserter is not None else math.inf
            if math.isfinite(due_time):
                due = math.ceil(due_time / self.time_step - 1e-9)
                stop = min(end, max(due, self.step_count + 1))
            self._advance_steps(stop - self.step_count)
            if math.isfinite(due_time) and self.time >= due_time - 1e-12:
                self._insert()

    def _insert(self):
        """Place the particles now due. They touch nothing, so no force changes: the neighbour
        list is rebuilt (carrying forces and histories) and stepping goes on."""
        data = self.state.to_numpy(["position", "radius"])
        types, positions, velocities = self.inserter.place(self.time, data["position"], data["radius"])
        if len(types):
            model = self.model
            self.state.add(types, positions, velocities, np.zeros_like(positions),
                           model.type_radius[types], model.type_mass[types])
            self._rebuild()

    def _advance_steps(self, n_steps: int):
        if n_steps <= 0:
            return
        state, stepper = self.state, self.stepper
        fraction = 0.5
        remaining = n_steps
        while remaining > 0:
            if self.serial:
                if self.first_step_seconds is None:  # compiles the multi-step kernel
                    compile_start = _time.perf_counter()
                    stepper.serial_steps(state.count, 0, fraction)
                    self.first_step_seconds = _time.perf_counter() - compile_start
                result = stepper.serial_steps(state.count, remaining, fraction)
                done, rebuild = abs(result), result < 0
            else:
                done = 1
                step_start = _time.perf_counter()
                rebuild = stepper.step(state.count, fraction)
                if self.first_step_seconds is None:
                    self.first_step_seconds = _time.perf_counter() - step_start
            remaining -= done
            self.step_count += done
            fraction = 1.0
            if rebuild:
                self._rebuild()
                self._compute_forces()
        stepper.kick(state.count, 0.5, self.serial)
        if self.triangles.n and self.forces.mesh_overflow():
            raise RuntimeError(
                f"a particle touched more than {len(state.mesh_triangle.to_numpy()[0])} mesh "
                "triangles at once (distinct local minima of the distance) at "
                f"t = {self.time:.6g} s; contacts would be lost, so the run stops. Coarsen the "
                "mesh or raise tdem.engine.forces.MESH_CONTACT_SLOTS")

    def start_up_seconds(self) -> dict:
        """Wall time of building this simulation and of its first step (s): mostly compiling
        the kernels, or loading them from Taichi's offline cache once a scene has run."""
        times = {"setup_seconds": self.setup_seconds}
        if self.first_step_seconds is not None:
            times["first_step_seconds"] = self.first_step_seconds
        return times

    # ------------------------------------------------------------------ measurements
    def particles(self, fields=None) -> dict[str, np.ndarray]:
        """Copies of the particle fields (SI), in memory order (use ``particle_id`` to match)."""
        return self.state.to_numpy(fields)

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy, J."""
        return float(self.state.kinetic_energy(self.state.count))

    def max_overlap_ratio(self) -> float:
        """Largest contact overlap / particle diameter at the last force evaluation."""
        if self.state.count == 0:
            return 0.0
        return float(self.state.overlap_ratio.to_numpy()[: self.state.count].max())

    def contacts_per_particle(self) -> float:
        """Mean number of touching neighbours (particle–particle) per particle."""
        owner, neighbour, _ = self.neighbors.pairs_numpy(self.state.count)
        if not len(owner):
            return 0.0
        position = self.state.position.to_numpy()
        radius = self.state.radius.to_numpy()
        distance = np.linalg.norm(position[owner] - position[neighbour], axis=1)
        return float(np.count_nonzero(distance < radius[owner] + radius[neighbour]) / max(self.state.count, 1))

    def settling(self) -> tuple[float, float]:
        """(fraction of particles slower than :data:`SETTLED_SPEED`, fastest speed in m/s)."""
        speed = np.linalg.norm(self.state.velocity.to_numpy()[: self.state.count], axis=1)
        if not len(speed):
            return 1.0, 0.0
        return float(np.mean(speed < SETTLED_SPEED)), float(speed.max())

    def behind_plane_walls(self) -> np.ndarray:
        """Per particle (memory order), whether its centre lies behind a plane wall — through it."""
        count = self.state.count
        if not count or not self.model.n_plane_walls:
            return np.zeros(count, dtype=bool)
        return np.any(self.model.plane_distances(self.state.position.to_numpy()[:count]) < 0.0, axis=1)

    def describe_leak(self) -> str:
        """Where the latest leaked particle went and the likely cause."""
        model = self.model
        behind = np.nonzero(self.behind_plane_walls())[0]
        if len(behind):
            data = self.particles(["position", "velocity", "particle_id"])
            index = int(behind[0])
            position = data["position"][index]
            wall = model.wall_names[int(np.argmin(self.model.plane_distances(position[None])[0]))]
            where = (f"particle id {int(data['particle_id'][index])} lies behind plane wall {wall!r} at "
                     f"{np.array2string(position, precision=4)} m")
            speed = float(np.linalg.norm(data["velocity"][index]))
            radius = float(self.state.radius.to_numpy()[index])
        else:
            record = self.removed[-1]
            position, velocity = np.asarray(record["position"]), np.asarray(record["velocity"])
            low, high = np.asarray(model.domain_min), np.asarray(model.domain_max)
            faces = [f"{'xyz'[axis]} {'min' if position[axis] < low[axis] else 'max'}" for axis in range(3)
                     if position[axis] < low[axis] or position[axis] > high[axis]]
            where = (f"particle id {record['id']} left the domain through its {' and '.join(faces) or 'edge'} "
                     f"face at {np.array2string(position, precision=4)} m, t = {record['time']:.6g} s")
            speed = float(np.linalg.norm(velocity))
            radius = float(model.type_radius.min())
        travel = speed * self.time_step
        cause = (f"moving {speed:.3g} m/s it travels {travel:.3g} m per step, {100 * travel / radius:.3g} % of "
                 "its radius; ")
        if travel > TUNNELLING_TRAVEL_RATIO * radius:
            cause += "fast enough to pass through a wall between two steps: lower the time step"
        else:
            cause += ("too slow to jump a wall, so either a wall let it through (too soft for the impact: "
                      "raise the stiffness; or a gap in the geometry) or the domain ends where a particle "
                      "may go (enlarge simulation.domain_min / domain_max)")
        return f"{where}; {cause}"

    def deepest_contact(self, index: int) -> str:
        """What particle ``index`` (memory order) overlaps most: another particle, a plane wall
        or a mesh wall, with the overlap (m)."""
        from .insertion import closest_points_on_triangles_grid

        model, count = self.model, self.state.count
        position = self.state.position.to_numpy()[:count]
        radius = self.state.radius.to_numpy()[:count]
        ids = self.state.particle_id.to_numpy()[:count]
        centre, own = position[index], radius[index]
        candidates = []
        gap = np.linalg.norm(position - centre, axis=1) - radius - own
        gap[index] = np.inf
        other = int(np.argmin(gap))
        if np.isfinite(gap[other]):
            candidates.append((-gap[other], f"particle id {int(ids[other])}"))
        for distance, name in zip(self.model.plane_distances(centre[None])[0], model.wall_names):
            candidates.append((own - float(distance), f"plane wall {name!r}"))
        for mesh in self.case.mesh_walls:
            closest = closest_points_on_triangles_grid(centre[None], mesh.vertices[mesh.faces])[0]
            candidates.append((own - float(np.linalg.norm(closest - centre, axis=1).min()), f"mesh wall {mesh.name!r}"))
        overlap, partner = max(candidates) if candidates else (0.0, "nothing")
        return f"{partner} (overlap {overlap:.3g} m)"

    def is_settled(self) -> bool:
        """The settling criterion (:func:`settled`) on the current state."""
        return settled(*self.settling())

    def snapshot_data(self) -> dict:
        """The state in the run.h5 snapshot layout, sorted by particle id, with the contact
        histories (for resuming) as extra datasets."""
        data = self.state.to_numpy()
        order = np.argsort(data["particle_id"], kind="stable")
        owner, neighbour, history = self.neighbors.pairs_numpy(self.state.count)
        ids = data["particle_id"]
        keep = ids[owner] < ids[neighbour]  # each pair once
        in_contact = np.any(history[keep] != 0.0, axis=1)
        pair_ids = np.stack([ids[owner][keep], ids[neighbour][keep]], axis=1)[in_contact]
        wall_history = self.state.wall_history.to_numpy()[: self.state.count, : self.model.n_plane_walls]
        extra = {
            "contact_pair_id": pair_ids.astype(np.int64).reshape(-1, 2),
            **self._history_datasets("contact", history[keep][in_contact].reshape(-1, self.slots.history_size)),
            **self._history_datasets("wall", wall_history[order]),
            "force": data["force"][order],
            "torque": data["torque"][order],
        }
        if self.triangles.n:
            extra["mesh_triangle"] = self.state.mesh_triangle.to_numpy()[: self.state.count][order]
            extra["mesh_contact_point"] = self.state.mesh_point.to_numpy()[: self.state.count][order]
            extra.update(self._history_datasets(
                "mesh", self.state.mesh_history.to_numpy()[: self.state.count][order]))
        resume = {"next_id": int(self.state.next_id), "streams": []}
        for stream in (self.inserter.streams if self.inserter else []):
            resume["streams"].append({"inserted": stream.inserted, "deficit": stream.deficit,
                                      "retry_after": stream.retry_after,
                                      "failed_attempts": stream.failed_attempts,
                                      "rng": stream.rng.bit_generator.state})
        return {
            "id": ids[order].astype(np.int64),
            "type": data["particle_type"][order].astype(np.int32),
            "radius": data["radius"][order],
            "position": data["position"][order],
            "velocity": data["velocity"][order],
            "angular_velocity": data["angular_velocity"][order],
            "extra": extra,
            "attrs": {"resume_state": json.dumps(resume)},
        }

    def _history_datasets(self, prefix: str, history: np.ndarray) -> dict:
        """Contact histories as snapshot datasets, one per part (``<prefix>_tangential_displacement``,
        m, and with EPSD ``<prefix>_rolling_torque``, N·m)."""
        return {f"{prefix}_{name}": history[..., first:end] for name, first, end in self.slots.history_parts}

    def _saved_history(self, snapshot: dict, prefix: str):
        """The parts of :meth:`_history_datasets` joined again (None if the snapshot has none);
        a part the snapshot lacks (written without EPSD) is zero."""
        first_name = f"{prefix}_{self.slots.history_parts[0][0]}"
        if first_name not in snapshot:
            return None
        base = np.asarray(snapshot[first_name])
        parts = [np.asarray(snapshot[f"{prefix}_{name}"]) if f"{prefix}_{name}" in snapshot
                 else np.zeros(base.shape[:-1] + (end - first,)) for name, first, end in self.slots.history_parts]
        return np.concatenate(parts, axis=-1)

    def restore(self, snapshot: dict):
        """Continue from a snapshot of :meth:`snapshot_data` (as :func:`read_snapshot` gives it):
        particles, forces, every contact history, the insertion streams and their random
        state, the step count. Forces are not recomputed (that would advance the springs)."""
        model, state = self.model, self.state
        ids = np.asarray(snapshot["id"], dtype=np.int64)
        types = np.asarray(snapshot["type"], dtype=np.int32)
        resume = json.loads(snapshot["resume_state"])
        state.count = 0
        state.add(types, snapshot["position"], snapshot["velocity"], snapshot["angular_velocity"],
                  model.type_radius[types], model.type_mass[types])
        state.set_numpy("particle_id", ids)
        state.next_id = resume["next_id"]
        self._rebuild(first=True)
        memory_ids = state.particle_id.to_numpy()[: state.count]
        saved_row = np.searchsorted(ids, memory_ids)  # snapshot row of each memory slot
        for name, field_name in (("force", "force"), ("torque", "torque")):
            state.set_numpy(field_name, np.asarray(snapshot[name])[saved_row])
        for saved_all, target in ((self._saved_history(snapshot, "wall"), state.wall_history),
                                  (snapshot.get("mesh_triangle"), state.mesh_triangle),
                                  (snapshot.get("mesh_contact_point"), state.mesh_point),
                                  (self._saved_history(snapshot, "mesh"), state.mesh_history)):
            if saved_all is not None and np.size(saved_all):
                values = target.to_numpy()
                saved = np.asarray(saved_all)[saved_row]
                values[: state.count, : saved.shape[1]] = saved
                target.from_numpy(values)
        owner, neighbour, _ = self.neighbors.pairs_numpy(state.count)
        low = np.minimum(memory_ids[owner], memory_ids[neighbour])
        high = np.maximum(memory_ids[owner], memory_ids[neighbour])
        pairs = np.asarray(snapshot["contact_pair_id"], dtype=np.int64).reshape(-1, 2)
        if len(pairs) and len(owner):
            key_bits = np.int64(1) << 32
            saved_keys = pairs[:, 0] * key_bits + pairs[:, 1]
            by_key = np.argsort(saved_keys)
            wanted = low * key_bits + high
            found = np.clip(np.searchsorted(saved_keys[by_key], wanted), 0, len(saved_keys) - 1)
            match = saved_keys[by_key][found] == wanted
            history = self.neighbors.pairs.history.to_numpy()
            saved_history = self._saved_history(snapshot, "contact")[by_key][found]
            _, position, owned = self.neighbors.owned_positions(state.count)  # each pair's own slot
            history[position[owned]] = np.where(match[owned, None], saved_history[owned], 0.0)
            self.neighbors.pairs.history.from_numpy(history)
        for stream, saved in zip(self.inserter.streams if self.inserter else [], resume["streams"]):
            stream.inserted, stream.deficit = saved["inserted"], saved["deficit"]
            stream.retry_after, stream.failed_attempts = saved["retry_after"], saved["failed_attempts"]
            stream.rng.bit_generator.state = saved["rng"]
        self.step_count = int(snapshot["step"])

    # ------------------------------------------------------------------ a whole run
    def run(self, out_dir: str | Path | None = None, progress: bool = True) -> Path:
        """Run to ``simulation.duration`` (or until settled), writing the run folder."""
        return _Run(self, out_dir, progress).execute()


class _Run:
    """The outer loop of :meth:`Simulation.run`: schedule, writers, signals, guard."""

    def __init__(self, sim: Simulation, out_dir, progress: bool, resuming: bool = False):
        from .io.run_folder import RunWriter

        self.sim = sim
        case = sim.case
        if out_dir is None:
            stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
            out_dir = Path("runs") / f"{case.name}-{stamp}"
        self.out_dir = Path(out_dir)
        model = sim.model
        self.resuming = resuming
        dt = sim.time_step
        self.total_steps = max(1, int(math.ceil(case.simulation["duration"] / dt - 1e-9)))
        snapshot_interval = case.output["snapshot_interval"]
        self.snapshot_every = max(1, int(round(snapshot_interval / dt))) if snapshot_interval > 0 else 0
        n_snapshots = (self.total_steps // self.snapshot_every if self.snapshot_every else 0) + 2  # + first, final
        _check_disk_space(self.out_dir, n_snapshots, sim.state.capacity)
        if resuming:
            self.writer = RunWriter.append(self.out_dir)
        else:
            self.writer = RunWriter(self.out_dir, case.name, resolved_toml(case), model.type_names,
                                    2.0 * model.type_radius, model.type_density,
                                    {mesh.name: (mesh.vertices, mesh.faces) for mesh in case.mesh_walls})
            # what the kernels were compiled with, e.g. "normal:hertz, tangential:history:rescale"
            self.writer.h5.attrs["contact_slots"] = ", ".join(sim.slots.compiled)
            self.writer.h5.attrs["cohesion_reach_m"] = float(sim.slots.reach)
        frame_interval = case.output["frame_interval"]
        self.frame_every = max(1, int(round(frame_interval / dt))) if frame_interval > 0 else 0
        self.frames = None  # the in-run frame writer, made at the first frame
        log_interval = case.output["log_interval"]
        if log_interval == "auto":
            self.log_every = max(1, self.total_steps // DEFAULT_LOG_LINES)
        else:
            self.log_every = max(1, int(round(log_interval / dt)))
        self.progress = progress
        self.last_logged_step = sim.step_count
        self.work_done = 0  # particle-steps since this process started the run (for time left)
        self.stop_reason = None
        self.last_good = None
        # speeds beyond this mean energy is being created (simulation.max_speed_ratio)
        self.speed_limit = case.simulation["max_speed_ratio"] * fastest_possible_speed(case)
        self.leaks_reported = 0
        self.leak_warnings = 0
        self.inserted_at_last_log: dict[int, int] = {}  # per insertion stream
        self.blocked_streams: set[int] = set()  # streams warned about

    def _request_stop(self, signum, frame):
        self.stop_reason = f"interrupted by {signal.Signals(signum).name}"

    def _log(self, wall_start):
        sim = self.sim
        energy = sim.kinetic_energy()
        record = {
            "time": sim.time, "step": sim.step_count, "particles": sim.n_particles,
            "kinetic_energy": energy, "max_overlap_ratio": sim.max_overlap_ratio(),
            "removed": len(sim.removed), "wall_seconds": _time.perf_counter() - wall_start,
            "rebuilds": sim.neighbors.rebuilds,
        }
        record["slow_fraction"], record["max_speed"] = sim.settling()
        record["leaked"] = len(sim.removed) + int(sim.behind_plane_walls().sum())
        if sim.inserter is not None:
            record["inserted"] = sum(stream.inserted for stream in sim.inserter.streams)
            record["insertion_deficit"] = sim.inserter.deficit
            self._warn_about_blocked_streams(record["time"])
        self.writer.log_line(record)
        self.work_done += record["particles"] * (record["step"] - self.last_logged_step)
        self.last_logged_step = record["step"]
        return record

    def _warn_about_blocked_streams(self, time: float):
        """Once per insertion stream: a warning when it placed none of the particles it owed over
        a whole log interval — its region is full or blocked by a wall (the run goes on trying)."""
        for index, stream in enumerate(self.sim.inserter.streams):
            before = self.inserted_at_last_log.get(index)
            self.inserted_at_last_log[index] = stream.inserted
            if stream.deficit and before == stream.inserted and index not in self.blocked_streams:
                self.blocked_streams.add(index)
                print(f"warning: insertion stream #{index + 1} ({self.sim.model.type_names[stream.type_index]}) "
                      f"placed none of the {stream.deficit} particles it owes by t = {time:.6g} s: its region "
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
        """Wall time to ``duration``: the cost so far per particle-step times the particle-steps
        still to come (the streams' schedule included), so a pour that is still filling up does
        not look shorter than it is."""
        if self.work_done <= 0 or record["wall_seconds"] <= 0:
            return float("nan")
        seconds_per_particle_step = record["wall_seconds"] / self.work_done
        dt = self.sim.time_step
        steps_left = self.total_steps - record["step"]
        samples = min(steps_left, PROJECTION_SAMPLES)
        if samples <= 0:
            return 0.0
        work_left = sum(max(self._projected_particles(record["time"] + (k + 0.5) * steps_left / samples * dt), 1)
                        for k in range(samples)) * steps_left / samples
        return seconds_per_particle_step * work_left

    def _print_progress(self, record):
        if not self.progress:
            return
        left = self._seconds_left(record)
        bound = "<=" if self.sim.case.simulation["stop_when_settled"] else "~"
        duration = self.sim.case.simulation["duration"]
        line = (f"t = {record['time']:.4g} / {duration:.4g} s  step {record['step']}  "
                f"particles {record['particles']}  KE {record['kinetic_energy']:.3e} J  "
                f"max overlap {100 * record['max_overlap_ratio']:.3f} % d  "
                f"wall {record['wall_seconds']:.1f} s  left {bound} {_format_seconds(left)}")
        print(line, file=sys.stderr, flush=True)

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
            self.last_good = (sim.time, sim.step_count, sim.snapshot_data())
            self._print_progress(self._log(wall_start))
            status = self._loop(wall_start)
        except OSError as error:  # a full disk or a vanished folder: keep what is written
            status = "write failed"
            self.stop_reason = (f"writing the run folder {self.out_dir} failed ({error}); the snapshots "
                                "written before are intact: free space (or fix the folder) and go on with "
                                f"`tdem simulate --resume {self.out_dir}`")
        finally:
            # an unstable run keeps its last good state; any other end keeps the current one
            final = self.last_good if status == "unstable" else (sim.time, sim.step_count, sim.snapshot_data())
            try:
                writer.final(*final, {"status": status, "removed": len(sim.removed),
                                      "neighbor_rebuilds": sim.neighbors.rebuilds,
                                      "insertion_deficit": sim.inserter.deficit if sim.inserter else 0,
                                      "leaked": self.leaks_reported, **sim.start_up_seconds()})
                if sim.removed:
                    writer.log_line({"removed_particles": sim.removed})
            except OSError:
                if status != "write failed":
                    raise
            finally:
                writer.close()
                for signum, handler in handlers.items():
                    signal.signal(signum, handler)
        if self.progress:
            print(f"{status}: {sim.step_count} steps, t = {sim.time:.4g} s, {sim.n_particles} particles, "
                  f"{len(sim.removed)} removed, {sim.neighbors.rebuilds} neighbour rebuilds, "
                  f"wall {_time.perf_counter() - wall_start:.1f} s -> {self.out_dir}", file=sys.stderr)
            start_up = sim.start_up_seconds()
            print(f"start-up: set-up {start_up['setup_seconds']:.1f} s, first step "
                  f"{start_up.get('first_step_seconds', 0.0):.1f} s (mostly compiling kernels; Taichi's "
                  "offline cache in ~/.cache/taichi makes the next start of this scene faster)",
                  file=sys.stderr)
        if status == "unstable":
            raise RuntimeError(self.stop_reason)
        if status == "write failed":
            raise OSError(self.stop_reason)
        return self.out_dir

    def _loop(self, wall_start) -> str:
        """Step to the end; returns the status: completed, settled, interrupted or unstable."""
        sim, writer = self.sim, self.writer
        while sim.step_count < self.total_steps:
            if self.stop_reason is not None:
                return "interrupted"
            # every boundary is a multiple of its interval, so a resumed run splits the steps
            # exactly as the original did
            targets = [self.total_steps, (sim.step_count // MAX_STEPS_PER_CHUNK + 1) * MAX_STEPS_PER_CHUNK,
                       (sim.step_count // self.log_every + 1) * self.log_every]
            for every in (self.snapshot_every, self.frame_every):
                if every:
                    targets.append((sim.step_count // every + 1) * every)
            sim.advance(min(targets) - sim.step_count)
            if sim.step_count % self.log_every == 0 or sim.step_count == self.total_steps:
                record = self._log(wall_start)
                problem = self._instability(record) or self._leak(record)
                if problem:
                    self.stop_reason = problem
                    return "unstable"
                self.last_good = (sim.time, sim.step_count, sim.snapshot_data())
                self._print_progress(record)
                if (sim.case.simulation["stop_when_settled"]
                        and (sim.inserter is None or sim.inserter.finished)
                        and settled(record["slow_fraction"], record["max_speed"])):
                    return "settled"
            if self.snapshot_every and sim.step_count % self.snapshot_every == 0:
                writer.snapshot(sim.time, sim.step_count, sim.snapshot_data())
            if self.frame_every and sim.step_count % self.frame_every == 0:
                self._write_frame()
        return "completed"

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

    def _instability(self, record) -> str | None:
        """A diagnosis when the state has gone wrong — a non-finite value, an overlap beyond
        ``simulation.max_overlap_ratio`` of a diameter, or a speed beyond
        ``simulation.max_speed_ratio`` times the fastest the scene allows — naming the particle,
        its contact and what to change; None when the state is sound."""
        sim = self.sim
        limit = sim.case.simulation["max_overlap_ratio"]
        finite = math.isfinite(record["kinetic_energy"]) and math.isfinite(record["max_overlap_ratio"])
        if finite and record["max_overlap_ratio"] <= limit and record["max_speed"] <= self.speed_limit:
            return None
        data = sim.particles(["position", "velocity", "overlap_ratio", "particle_id", "particle_type"])
        speed = np.linalg.norm(data["velocity"], axis=1)
        if finite and record["max_overlap_ratio"] > limit:
            culprit = int(np.argmax(data["overlap_ratio"]))
            what = (f"an overlap of {100 * data['overlap_ratio'][culprit]:.3g} % of a diameter (limit "
                    f"simulation.max_overlap_ratio = {limit:g}) with {sim.deepest_contact(culprit)}")
        elif finite:
            culprit = int(np.argmax(speed))
            what = (f"a speed of {speed[culprit]:.3g} m/s, more than simulation.max_speed_ratio = "
                    f"{sim.case.simulation['max_speed_ratio']:g} times the fastest that gravity and the "
                    f"initial and inserted speeds allow ({self.speed_limit / sim.case.simulation['max_speed_ratio']:.3g}"
                    " m/s): energy is being created")
        else:
            broken = ~np.all(np.isfinite(np.concatenate([data["position"], data["velocity"]], axis=1)), axis=1)
            culprit = int(np.argmax(broken | ~np.isfinite(data["overlap_ratio"])))
            what = f"non-finite positions or velocities ({int(broken.sum())} particles)"
        step = sim.model.step
        timing = (f"the step is {sim.time_step:.3g} s = {step.rayleigh_fraction:.3g} T_R and an impact at "
                  f"{step.max_impact_speed:.3g} m/s lasts {step.steps_per_contact:.1f} steps")
        if step.warnings():
            cause = f"likely cause: {timing}, too few; lower simulation.rayleigh_fraction (or time_step)"
        else:
            cause = (f"{timing}, enough, so the likely cause is particles too soft for their load or speed: "
                     "raise the Young's moduli or simulation.stiffness_scale")
        return (f"numerical instability at t = {sim.time:.6g} s: {what}, first at particle id "
                f"{int(data['particle_id'][culprit])} ({sim.model.type_names[data['particle_type'][culprit]]}) "
                f"at {np.array2string(data['position'][culprit], precision=4)} m moving "
                f"{float(np.linalg.norm(data['velocity'][culprit])):.3g} m/s; {cause}. The last good state "
                "is in /final; `tdem simulate --resume RUN_DIR --set KEY=VALUE` goes on from the last "
                "complete snapshot with changed settings.")

    def _write_frame(self):
        """``output.frame_interval``: a PNG of the scene (view ``iso``) in ``frames/iso/``,
        named by step, rendered from the state in memory (no snapshot needed)."""
        import imageio.v3 as imageio

        from .render.frames import FrameRenderer
        from .render.scene import ParticleFrame, TypeTable, WallMesh, plane_in_box

        sim = self.sim
        if self.frames is None:
            case, model = sim.case, sim.model
            low, high = case.simulation["domain_min"], case.simulation["domain_max"]
            walls = [WallMesh(mesh.name, mesh.vertices, mesh.faces) for mesh in case.mesh_walls]
            walls += [cut for cut in (plane_in_box(wall.point, wall.normal, low, high) for wall in case.plane_walls)
                      if cut is not None]
            renderer = FrameRenderer(walls, view="iso", size=IN_RUN_FRAME_SIZE,
                                     types=TypeTable(tuple(model.type_names), tuple(2.0 * model.type_radius)),
                                     particle_bounds=(np.asarray(low), np.asarray(high)), title=case.name)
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


def settled(slow_fraction: float, fastest: float) -> bool:
    """At least :data:`SETTLED_FRACTION` of the particles slower than :data:`SETTLED_SPEED`
    (``slow_fraction``) and none faster than :data:`SETTLED_MAX_SPEED` (``fastest``, m/s)."""
    return slow_fraction >= SETTLED_FRACTION and fastest < SETTLED_MAX_SPEED


def _format_seconds(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def resume(run_dir: str | Path, overrides: dict | None = None, progress: bool = True) -> Path:
    """Continue a run from its last complete state (``/final`` of an interrupted run, else the
    latest complete snapshot), with ``overrides`` (e.g. a longer ``simulation.duration``)
    applied to its resolved ``case.toml``; snapshots and log lines are appended."""
    from .case import load_case

    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml", overrides=overrides)
    sim = Simulation(case)
    sim.restore(latest_state(run_dir))
    return _Run(sim, run_dir, progress, resuming=True).execute()


def simulate(case: CaseSpec, out_dir=None, progress: bool = True) -> Path:
    """Build and run a case; returns the run folder."""
    return Simulation(case).run(out_dir, progress=progress)
