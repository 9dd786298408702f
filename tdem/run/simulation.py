"""A scene ready to step: the wiring of a validated case into an engine (state, neighbour list,
walls, contact forces, integrator, insertion) and the stepping between insertions.

Every step: integrate (kick + drift) → neighbour rebuild when a particle moved more than half
the skin (this also removes particles that left the domain and re-sorts the rest by cell) →
contact forces. No Python runs per particle; per step the host launches one kernel and reads one
flag. The rest of a run lives beside it: the outer loop and its schedule (:mod:`tdem.run.loop`),
checkpointing (:mod:`tdem.run.checkpoint`) and the diagnoses of what went wrong
(:mod:`tdem.run.diagnostics`).
"""
from __future__ import annotations

import math
import time as _time
import weakref
from pathlib import Path

import numpy as np

from tdem.backend.runtime import cpu_threads, ensure_taichi, forced_threads, on_gpu, stepping_lanes
from tdem.case import CaseSpec, load_case
from tdem.engine import pool
from tdem.io.run_folder import latest_state, read_snapshot  # noqa: F401  (part of the API here)
from tdem.run.checkpoint import restore, snapshot_data
from tdem.run.diagnostics import deepest_contact, describe_leak
from tdem.run.loop import RunLoop
from tdem.run.stepping_path import ALL_THREADS, ONE_THREAD, SteppingPath
from tdem.scene import Scene, build_scene, steps_to_reach
from tdem.scene.insertion import Inserter
from tdem.scene.settling import SETTLED_SPEED, settled

# At most this many particle-steps per launch of the multi-step kernels (about a second on one
# thread): Ctrl-C and SIGTERM are handled between launches.
PARTICLE_STEPS_PER_LAUNCH = 2_000_000
# Below this many particles a neighbour rebuild runs on one thread on the CPU, whichever way the
# steps run: Model F's pour at 5 173 spheres rebuilt in 12.5 ms on one thread and 11.7 ms on two
# (bench/profile.py --stepping "one thread" / "all threads", 71 rebuilds each).
PARALLEL_REBUILD_PARTICLES = 20_000
# On a GPU one thread is far slower than a CPU core: only tiny scenes take the serial path there.
SERIAL_BELOW_PARTICLES_GPU = 64


class Simulation:
    """One scene, built from a validated case, ready to step.

    >>> sim = Simulation(load_case("cases/examples/box_drop.toml"))
    >>> sim.advance(100)          # 100 time steps
    >>> sim.particles()["position"]
    """

    def __init__(self, case: CaseSpec, stepping: str | None = None):
        """``stepping``: ``"one thread"`` or ``"all threads"`` forces that way of stepping on the
        CPU; None (the default) takes what ``--threads`` forces, else the faster as measured
        (:mod:`tdem.run.stepping_path`)."""
        setup_start = _time.perf_counter()
        ensure_taichi()
        from tdem.engine.forces import ContactForces, compile_key
        from tdem.engine.integrate import Stepper
        from tdem.engine.neighbors import (SIZE_SAMPLE, SIZE_SAMPLE_SEED, NeighborList, bin_triangles,
                                           bin_triangles_by_level, cell_grid, size_levels)
        from tdem.engine.scene_data import scene_values
        from tdem.engine.state import ParticleState
        from tdem.engine.walls import PlaneWalls, TriangleWalls

        self.case = case
        self.scene: Scene = build_scene(case)
        scene = self.scene
        self.slots = scene.slots
        self.time_step = scene.step.time_step
        n_initial = len(scene.initial_position)
        capacity = max(n_initial + sum(insertion.count for insertion in case.insertions), 1)
        # pairs are listed out to the reach of any cohesion plus the motion skin
        skin = scene.skin + self.slots.reach
        max_radius = float(scene.type_radius_max.max())
        cell_size, dims = cell_grid(scene.domain_min, scene.domain_max, max_radius, skin, scene.periodic_axes)
        self.walls = PlaneWalls(scene.wall_points, scene.wall_normals)
        self.triangles = TriangleWalls(case.mesh_walls, first_wall_index=scene.n_plane_walls)
        # sizes drawn per particle: a grid per size level where levels pay (tdem.engine.neighbors.size_levels)
        self.size_levels = (size_levels(scene.domain_min, scene.domain_max, float(scene.type_radius.min()), max_radius,
                                        *scene.size_sample(SIZE_SAMPLE, SIZE_SAMPLE_SEED), skin, scene.periodic_axes)
                            if scene.sized_per_particle else [])
        n_cells = sum(level.n_cells for level in self.size_levels) or int(np.prod(dims))
        if not self.triangles.n:
            bins = None
        elif self.size_levels:
            bins = bin_triangles_by_level(self.triangles.corners, scene.domain_min, self.size_levels, skin)
        else:
            bins = bin_triangles(self.triangles.corners, scene.domain_min, dims, cell_size, max_radius + skin)
        need = pool.Capacity(particles=capacity, cells=n_cells, triangles=max(self.triangles.n, 1),
                             cell_triangle_entries=len(bins[1]) if bins else 1,
                             planes=max(scene.n_plane_walls, 1),
                             wall_kinds=max(scene.wall_pairs.effective_radius.shape[0], 1),
                             particle_kinds=max(len(scene.type_radius), 1))
        # the fields and compiled kernels of an earlier scene of the same physics, if one is free
        key = compile_key(self.slots, self.triangles.n > 0, scene.sized_per_particle, bool(scene.periodic_axes))
        self.engine = engine = pool.acquire(key, need)
        weakref.finalize(self, pool.release, engine)
        real, integer = scene_values(self.time_step, scene.gravity, scene.skin, self.slots.reach, scene.domain_min,
                                     cell_size, scene.domain_max, dims, scene.n_plane_walls, scene.periodic_axes,
                                     self.size_levels)
        engine.scene_real.from_numpy(real)
        engine.scene_int.from_numpy(integer)
        self.state = ParticleState(engine, capacity, scene.n_plane_walls)
        if n_initial:
            self.state.add(scene.initial_type, scene.initial_position, scene.initial_velocity,
                           scene.initial_angular_velocity, scene.initial_radius,
                           scene.particle_mass(scene.initial_type, scene.initial_radius))
        self.neighbors = NeighborList(engine, capacity, scene.domain_min, scene.domain_max, cell_size, dims, skin, bins,
                                      self.triangles.n)
        self.forces = ContactForces(self.slots, scene.type_pairs, scene.wall_pairs, self.walls, self.triangles, engine,
                                    scene.characteristic_speed)
        self.stepper = Stepper(engine, self.neighbors)
        self.inserter = None
        if case.insertions:
            self.inserter = Inserter(scene, self.triangles.corners if self.triangles.n else None)
        self.stepping = SteppingPath(_forced_stepping(stepping))
        self._path = self.stepping.forced or ONE_THREAD  # the way the current stretch steps
        self._compiled_paths: set[str] = set()  # whose multi-step kernel is compiled
        self._warm_paths: set[str] = set()  # whose rebuild kernels are compiled too
        self.step_count = 0
        self.removed: list[dict] = []  # one record per particle that left the domain
        self._rebuild(first=True)
        # the set-up force pass does not advance the springs (LIGGGHTS' setup: shearupdate = 0)
        self._compute_forces(spring_time_step=0.0)
        if self.stepping.may_use(ALL_THREADS, capacity) and cpu_threads() > 1:
            # compile (or load) the multi-step parallel kernel now, as part of the set-up, not
            # in the middle of the steps; a launch of no steps changes nothing
            self._launch_function(ALL_THREADS)(self.state.count, 0, 0.5)
            self._compiled_paths.add(ALL_THREADS)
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
                                         serial=self._serial_rebuild)
        if removed is not None:
            for index in range(len(removed["id"])):
                self.removed.append({
                    "id": int(removed["id"][index]), "time": self.time,
                    "position": removed["position"][index].tolist(),
                    "velocity": removed["velocity"][index].tolist()})

    @property
    def serial(self) -> bool:
        """Whether the current stretch of steps runs on one thread (:mod:`tdem.run.stepping_path`;
        on a GPU: tiny scenes)."""
        if on_gpu():
            return self.state.count < SERIAL_BELOW_PARTICLES_GPU
        return self._path == ONE_THREAD

    @property
    def _serial_rebuild(self) -> bool:
        """Whether a neighbour rebuild and the force pass after it run on one thread: on the CPU
        below :data:`PARALLEL_REBUILD_PARTICLES` always (one launch instead of thirteen, as fast
        there, and no second set of rebuild kernels to compile), above it as the steps run."""
        if on_gpu():
            return self.serial
        return self.serial or self.state.count < PARALLEL_REBUILD_PARTICLES

    @property
    def stepping_now(self) -> str:
        """How the latest steps ran: ``"one thread"``, ``"N threads"`` or ``"gpu"``."""
        if on_gpu():
            return "gpu"
        return ONE_THREAD if self.serial else f"{cpu_threads()} threads"

    def _compute_forces(self, spring_time_step: float | None = None):
        """The force pass; the springs advance by ``spring_time_step`` (s; default the step)."""
        self.stepper.forces_only(self.state.count,
                                 self.time_step if spring_time_step is None else spring_time_step,
                                 self._serial_rebuild)

    def advance(self, n_steps: int):
        """Advance ``n_steps`` time steps, inserting particles as they fall due; afterwards
        velocities are at the full step."""
        end = self.step_count + n_steps
        while self.step_count < end:
            stop = end
            due_time = self.inserter.next_time() if self.inserter is not None else math.inf
            if math.isfinite(due_time):
                due = steps_to_reach(due_time, self.time_step)
                stop = min(end, max(due, self.step_count + 1))
            self._advance_steps(stop - self.step_count)
            if math.isfinite(due_time) and self.time >= due_time - 1e-12:
                self._insert()

    def _insert(self):
        """Place the particles now due. They touch nothing, so no force changes: the neighbour
        list is rebuilt (carrying forces and histories) and stepping goes on."""
        data = self.state.to_numpy(["position", "radius"])
        types, positions, velocities, radii = self.inserter.place(self.time, data["position"], data["radius"])
        if len(types):
            self.state.add(types, positions, velocities, np.zeros_like(positions), radii,
                           self.scene.particle_mass(types, radii))
            self._rebuild()

    def _advance_steps(self, n_steps: int):
        if n_steps <= 0:
            return
        state, stepper = self.state, self.stepper
        fraction = 0.5
        remaining = n_steps
        while remaining > 0:
            if on_gpu() and not self.serial:  # one parallel step per launch
                step_start = _time.perf_counter()
                done, rebuild = 1, stepper.step(state.count, fraction)
                if self.first_step_seconds is None:
                    self.first_step_seconds = _time.perf_counter() - step_start
            else:
                path = self._path = self.stepping.next(state.count) if not on_gpu() else ONE_THREAD
                launch = self._launch_function(path)
                if path not in self._compiled_paths:  # compiles the multi-step kernel
                    compile_start = _time.perf_counter()
                    launch(state.count, 0, fraction)
                    self._compiled_paths.add(path)
                    if self.first_step_seconds is None:
                        self.first_step_seconds = _time.perf_counter() - compile_start
                stretch_start, cpu_start = _time.perf_counter(), _time.process_time()
                count = state.count
                most = self.stepping.particle_steps_per_launch(PARTICLE_STEPS_PER_LAUNCH)
                result = launch(count, min(remaining, max(1, most // max(count, 1))), fraction)
                done, rebuild = abs(result), result < 0
                # the lanes' CPU share: below one, a lane waited for one the system did not run
                launch_seconds = _time.perf_counter() - stretch_start
                cpu_share = ((_time.process_time() - cpu_start) / (launch_seconds * stepping_lanes())
                             if path == ALL_THREADS and launch_seconds > 0 else 1.0)
            remaining -= done
            self.step_count += done
            fraction = 1.0
            if rebuild:
                self._rebuild()
                self._compute_forces()
            if not on_gpu():
                # a path's first rebuild compiles (or loads) its rebuild kernels: that stretch is not timed
                if path in self._warm_paths or not rebuild:
                    self.stepping.record(path, count * done, _time.perf_counter() - stretch_start, cpu_share)
                if rebuild:
                    self._warm_paths.add(path)
        stepper.kick(state.count, 0.5, self.serial)
        if self.triangles.n and self.forces.mesh_overflow():
            raise RuntimeError(
                f"a particle touched more than {len(state.mesh_triangle.to_numpy()[0])} mesh "
                "triangles at once (distinct local minima of the distance) at "
                f"t = {self.time:.6g} s; contacts would be lost, so the run stops. Coarsen the "
                "mesh or raise tdem.engine.forces.MESH_CONTACTS_PER_PARTICLE")

    def _launch_function(self, path: str):
        """``launch(n, n_steps, first_fraction)`` of the multi-step kernel for ``path``."""
        stepper = self.stepper
        if path == ONE_THREAD:
            return stepper.serial_steps
        lanes = stepping_lanes()
        return lambda n, n_steps, first_fraction: stepper.parallel_steps(n, n_steps, first_fraction, lanes)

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

    def log_measures(self) -> dict:
        """What a log record reads, in one launch without copying the arrays: kinetic energy (J),
        the largest overlap ratio, the fraction of particles slower than :data:`SETTLED_SPEED`
        (``slow_fraction``), the fastest speed (m/s) and the centres behind a plane wall."""
        measures = self.state.log_measures(SETTLED_SPEED)
        slow = measures.pop("slow_count")
        measures["slow_fraction"] = slow / self.state.count if self.state.count else 1.0
        measures["behind_plane_walls"] = int(measures["behind_plane_walls"])
        return measures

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
        if not count or not self.scene.n_plane_walls:
            return np.zeros(count, dtype=bool)
        return np.any(self.scene.plane_distances(self.state.position.to_numpy()[:count]) < 0.0, axis=1)

    def describe_leak(self) -> str:
        """Where the latest leaked particle went and the likely cause (:mod:`tdem.run.diagnostics`)."""
        return describe_leak(self)

    def deepest_contact(self, index: int) -> str:
        """What particle ``index`` (memory order) overlaps most, with the overlap (m)."""
        return deepest_contact(self, index)

    def is_settled(self) -> bool:
        """The settling criterion (:func:`settled`) on the current state."""
        return settled(*self.settling())

    def snapshot_data(self) -> dict:
        """The state in the run.h5 snapshot layout with every contact history (:mod:`tdem.run.checkpoint`)."""
        return snapshot_data(self)

    def restore(self, snapshot: dict):
        """Continue from a snapshot of :meth:`snapshot_data` (:func:`tdem.run.checkpoint.restore`)."""
        restore(self, snapshot)

    # ------------------------------------------------------------------ a whole run
    def run(self, out_dir: str | Path | None = None, progress: bool = True) -> Path:
        """Run to ``simulation.duration`` (or until settled), writing the run folder."""
        return RunLoop(self, out_dir, progress).execute()


def _forced_stepping(stepping: str | None) -> str | None:
    """The way of stepping forced on a new simulation: ``stepping`` when given; one thread on a
    GPU (one parallel step per launch, tiny scenes the serial kernel: no lanes, no trial), with one
    CPU, or under ``--threads 1``; all threads under ``--threads N``; else None (measured)."""
    if on_gpu():
        return ONE_THREAD
    if stepping is None:
        threads = forced_threads()
        if cpu_threads() == 1 or threads == 1:
            return ONE_THREAD
        if threads is not None:
            return ALL_THREADS
    return stepping


def resume(run_dir: str | Path, overrides: dict | None = None, progress: bool = True) -> Path:
    """Continue a run from its last complete state (``/final`` of an interrupted run, else the
    latest complete snapshot), with ``overrides`` (e.g. a longer ``simulation.duration``)
    applied to its resolved ``case.toml``, which then holds them; snapshots and log lines are
    appended."""
    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml", overrides=overrides)
    sim = Simulation(case)
    sim.restore(latest_state(run_dir))
    return RunLoop(sim, run_dir, progress, resuming=True).execute()


def simulate(case: CaseSpec, out_dir=None, progress: bool = True) -> Path:
    """Build and run a case; returns the run folder."""
    return Simulation(case).run(out_dir, progress=progress)
