"""Velocity-Verlet time integration of sphere translation and rotation (LAMMPS/LIGGGHTS
``fix nve/sphere``): half kick, drift, forces, half kick. The second half kick of one step and
the first of the next are fused into one full kick, so a step is one integration pass and one
force pass; forces are evaluated with the half-step velocities, as in LIGGGHTS.

The stepping kernel, :meth:`StepKernels.run`, runs the same per-particle functions three ways:
- parallel, one step per launch (large scenes);
- on one thread, many steps per launch, for small scenes where a parallel launch (~80 µs here)
  costs more than the work;
- the force pass alone (the set-up pass).
It is compiled once per choice of physics (:func:`step_kernels`) and takes the whole scene as
arrays; :class:`Stepper` binds it to one scene's arrays (:class:`tdem.engine.launch.PreparedKernel`),
so that a launch passes only the step count and fractions.
"""

import functools
from collections import namedtuple

import taichi as ti

from .forces import MESH_OVERFLOW, MOVED_TOO_FAR, force_functions
from .launch import PreparedKernel
from .neighbors import NeighborArrays
from .scene_data import SceneView
from .state import ParticleArrays
from .views import ARRAY
from .walls import PlaneArrays, TriangleArrays

f64 = ti.f64
Tables = namedtuple("Tables", "type wall")

# the run kernel's modes (compile time)
FORCES_ONLY = 0
PARALLEL_STEP = 1
SERIAL_STEPS = 2


@ti.func
def kick_particle(state: ti.template(), scene: ti.template(), i, fraction):
    """v += fraction·dt·(F/m + g); ω += fraction·dt·T/I."""
    duration = fraction * scene.time_step
    state.velocity[i] += duration * (state.force[i] * state.inverse_mass[i] + scene.gravity)
    state.angular_velocity[i] += duration * state.torque[i] * state.inverse_inertia[i]


@ti.func
def kick_drift_particle(state: ti.template(), scene: ti.template(), i, fraction):
    """Kick, then x += dt·v; returns 1 if the particle moved more than half the skin."""
    kick_particle(state, scene, i, fraction)
    state.position[i] += scene.time_step * state.velocity[i]
    moved = 0
    if (state.position[i] - state.position_at_rebuild[i]).norm_sqr() > scene.half_skin_squared:
        moved = 1
    return moved


@ti.data_oriented
class StepKernels:
    """The stepping kernels for one choice of physics (a :func:`tdem.engine.forces.compile_key`)."""

    def __init__(self, key: tuple):
        self.forces = force_functions(key)

    @ti.kernel
    def run(self, position: ARRAY, velocity: ARRAY, angular_velocity: ARRAY, force: ARRAY, torque: ARRAY,
            position_at_rebuild: ARRAY, radius: ARRAY, inverse_mass: ARRAY, inverse_inertia: ARRAY,
            particle_type: ARRAY, particle_id: ARRAY, overlap_ratio: ARRAY, wall_history: ARRAY,
            mesh_triangle: ARRAY, mesh_point: ARRAY, mesh_history: ARRAY,
            start: ARRAY, count: ARRAY, lower: ARRAY, pair_index: ARRAY, pair_history: ARRAY, pair_mirror: ARRAY,
            pair_result: ARRAY, triangle_start: ARRAY, triangle_count: ARRAY, triangle_index: ARRAY,
            corner_a: ARRAY, corner_b: ARRAY, corner_c: ARRAY, triangle_normal: ARRAY, vertex_id: ARRAY,
            owned: ARRAY, triangle_wall: ARRAY, plane_point: ARRAY, plane_normal: ARRAY,
            type_table: ARRAY, wall_table: ARRAY, flags: ARRAY, scene_real: ARRAY, scene_int: ARRAY,
            n: ti.i32, n_steps: ti.i32, first_fraction: f64, spring_time_step: f64,
            mode: ti.template(), serial: ti.template()) -> ti.i32:
        """Steps of particles [0, n) by ``mode``:

        - FORCES_ONLY: the force pass alone, the springs advanced by ``spring_time_step`` (s; 0
          in the set-up pass, as LIGGGHTS' set-up, shearupdate = 0), on one thread if ``serial``;
          returns 0.
        - PARALLEL_STEP: one whole step in one launch: kick (``first_fraction`` of dt) + drift in
          parallel, then, unless a particle moved more than half the skin, the force pass.
          Returns 1 when the forces were *not* computed because the list must be rebuilt first.
        - SERIAL_STEPS: up to ``n_steps`` whole steps on one thread. Stops after the drift of a
          step in which a particle moved more than half the skin, *before* that step's forces,
          and returns −(steps done); otherwise returns the steps done.
        """
        state = ti.static(ParticleArrays(position, velocity, angular_velocity, force, torque,
                                         position_at_rebuild, radius, inverse_mass, inverse_inertia,
                                         particle_type, particle_id, overlap_ratio, wall_history,
                                         mesh_triangle, mesh_point, mesh_history))
        neighbors = ti.static(NeighborArrays(start, count, lower, pair_index, pair_history, pair_mirror,
                                             pair_result, triangle_start, triangle_count, triangle_index))
        triangles = ti.static(TriangleArrays(corner_a, corner_b, corner_c, triangle_normal, vertex_id, owned,
                                             triangle_wall))
        planes = ti.static(PlaneArrays(plane_point, plane_normal))
        tables = ti.static(Tables(type_table, wall_table))
        scene = ti.static(SceneView((scene_real, scene_int)))
        result = 0
        if ti.static(mode == FORCES_ONLY):
            ti.loop_config(serialize=serial)
            for p in range(n):
                self.forces.owned_pairs(state, neighbors, tables, scene, p, spring_time_step)
            ti.loop_config(serialize=serial)
            for p in range(n):
                self.forces.gather(state, neighbors, planes, triangles, tables, scene, flags, p, spring_time_step)
        elif ti.static(mode == PARALLEL_STEP):
            time_step = scene.time_step
            flags[MOVED_TOO_FAR] = 0
            for i in range(n):
                if kick_drift_particle(state, scene, i, first_fraction):
                    flags[MOVED_TOO_FAR] = 1
            for p in range(n):
                if flags[MOVED_TOO_FAR] == 0:
                    self.forces.owned_pairs(state, neighbors, tables, scene, p, time_step)
            for p in range(n):
                if flags[MOVED_TOO_FAR] == 0:
                    self.forces.gather(state, neighbors, planes, triangles, tables, scene, flags, p, time_step)
            result = flags[MOVED_TOO_FAR]
        else:
            time_step = scene.time_step
            done = 0
            rebuild = 0
            fraction = first_fraction
            ti.loop_config(serialize=True)
            for _ in range(n_steps):
                moved = 0
                for i in range(n):
                    moved |= kick_drift_particle(state, scene, i, fraction)
                done += 1
                fraction = 1.0
                if moved:
                    rebuild = 1
                    break
                for p in range(n):
                    self.forces.owned_pairs(state, neighbors, tables, scene, p, time_step)
                for p in range(n):
                    self.forces.gather(state, neighbors, planes, triangles, tables, scene, flags, p, time_step)
            result = done
            if rebuild:
                result = -done
        return result

    @ti.kernel
    def kick(self, velocity: ARRAY, angular_velocity: ARRAY, force: ARRAY, torque: ARRAY, inverse_mass: ARRAY,
             inverse_inertia: ARRAY, scene_real: ARRAY, scene_int: ARRAY, n: ti.i32, fraction: f64,
             serial: ti.template()):
        """Kick of particles [0, n) (completes a step)."""
        state = ti.static(_Kicked(velocity, angular_velocity, force, torque, inverse_mass, inverse_inertia))
        scene = ti.static(SceneView((scene_real, scene_int)))
        ti.loop_config(serialize=serial)
        for i in range(n):
            kick_particle(state, scene, i, fraction)


_Kicked = namedtuple("_Kicked", "velocity angular_velocity force torque inverse_mass inverse_inertia")


@functools.lru_cache(maxsize=None)
def step_kernels(key: tuple) -> StepKernels:
    """The one :class:`StepKernels` of this process for a compile key."""
    return StepKernels(key)


class Stepper:
    """The stepping kernels bound to one scene: its state, neighbour list, walls, tables and
    scalars. Rebinds itself when the neighbour list replaced a buffer."""

    def __init__(self, key: tuple, state, neighbors, forces, scene):
        self.kernels = step_kernels(key)
        self.state, self.neighbors, self.forces, self.scene = state, neighbors, forces, scene
        self._bound = {}
        self._generation = None

    def _prepared(self, mode, serial: bool = False):
        if self._generation != self.neighbors.generation:
            self._bound.clear()
            self._generation = self.neighbors.generation
        key = (mode, serial)
        if key not in self._bound:
            arrays = (*self.state.arrays, *self.neighbors.arrays, *self.forces.arrays, *self.scene.arrays)
            if mode == "kick":
                state = self.state
                self._bound[key] = PreparedKernel(
                    self.kernels.kick, state.velocity, state.angular_velocity, state.force, state.torque,
                    state.inverse_mass, state.inverse_inertia, *self.scene.arrays, 0, 0.0, serial)
            else:
                self._bound[key] = PreparedKernel(self.kernels.run, *arrays, 0, 0, 0.0, 0.0, mode, serial)
        return self._bound[key]

    def forces_only(self, n: int, spring_time_step: float, serial: bool):
        """The force pass on particles [0, n), springs advanced by ``spring_time_step`` (s)
        (``serial``: on one thread)."""
        self._prepared(FORCES_ONLY, serial)(n, 0, 0.0, spring_time_step)

    def step(self, n: int, fraction: float) -> bool:
        """One parallel step (first kick ``fraction`` of dt); True when the list must be rebuilt
        before the forces."""
        return bool(self._prepared(PARALLEL_STEP)(n, 1, fraction, 0.0))

    def serial_steps(self, n: int, n_steps: int, first_fraction: float) -> int:
        """Up to ``n_steps`` steps on one thread (see :meth:`StepKernels.run`)."""
        return self._prepared(SERIAL_STEPS)(n, n_steps, first_fraction, 0.0)

    def kick(self, n: int, fraction: float, serial: bool):
        """The closing half kick of particles [0, n)."""
        self._prepared("kick", serial)(n, fraction)
