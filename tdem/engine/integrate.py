"""Velocity-Verlet time integration of sphere translation and rotation (LAMMPS/LIGGGHTS
``fix nve/sphere``): half kick, drift, forces, half kick. The second half kick of one step and
the first of the next are fused into one full kick, so a step is one integration pass and one
force pass; forces are evaluated with the half-step velocities, as in LIGGGHTS.

The stepping kernel, :meth:`StepKernels.run`, runs the same per-particle functions four ways:
- on every CPU thread, many steps per launch (:data:`PARALLEL_STEPS`, below);
- parallel, one step per launch (the GPU);
- on one thread, many steps per launch;
- the force pass alone (the set-up pass).

Many parallel steps in one launch. Taichi wakes its CPU threads for every parallel loop and puts
them to sleep after it; on the two-core reference machine that costs about as much as the work
of a 5000-sphere step (three loops), so two threads stepping one loop at a time are no faster
than one. The multi-step parallel kernel wakes them once per launch instead: one *lane* per
thread runs every step's two phases (owned pairs; the gather fused with the next step's kick +
drift, so a step sweeps the particles twice, not three times), taking chunks of
:data:`PARTICLES_PER_CHUNK` particles from a shared counter, and waits at the end of each phase
until every chunk of it is done (a barrier on a second counter). A lane waits only for chunks
that another lane has taken and is working on, so the kernel cannot dead-lock when the runtime
runs the lanes one after another (one thread: the first lane takes every chunk). Each
particle's arithmetic is the same whichever lane does it, so every way of stepping gives the
same numbers bit for bit.
It is an engine's (:mod:`tdem.engine.pool`): compiled once for the engine's fields and physics,
and fed each scene's scalars as data.
"""

from collections import namedtuple

from tdem.backend.taichi_api import ti
from tdem.engine.forces import MOVED_TOO_FAR
from tdem.engine.neighbors import minimum_image, neighbor_arrays, wrapped_position
from tdem.engine.views import new_field

f64 = ti.f64
# an engine's two contact parameter tables: particle pairs and (wall, particle type)
Tables = namedtuple("Tables", "type wall")

# the run kernel's modes (compile time)
FORCES_ONLY = 0
PARALLEL_STEP = 1
SERIAL_STEPS = 2
PARALLEL_STEPS = 3
# the phases of the multi-step kernels (compile time): a launch starts with a kick + drift, then
# each step is two phases: its owned pairs, then the gather, fused with the next step's kick +
# drift (a particle's force is complete once it is gathered, and no later particle's gather reads
# its position), except after the launch's last step
KICK_DRIFT = 0
OWNED_PAIRS = 1
GATHER = 2
GATHER_KICK_DRIFT = 3
# Taichi's CPU backend hands a parallel range loop to its threads in tasks of at least this many
# iterations (Taichi 1.7's cpu_parallel_range_for; measured: a loop of 512 iterations runs on one
# thread, 1024 on two): lanes this many iterations apart run on different threads.
CPU_TASK_ITERATIONS = 512
# Particles a lane takes at a time: small enough to balance a pour whose mesh contacts gather
# in a few cells, large enough that taking a chunk (one atomic add) costs nothing by comparison.
PARTICLES_PER_CHUNK = 64
# the multi-step parallel kernel's counters (StepKernels.barrier): chunks taken (numbered over
# the whole launch: phase g's C chunks are g·C … (g+1)·C − 1), chunks done, and the steps done
# counters, each on a cache line of its own (16 i32 = 64 bytes), so that a lane polling one does
# not slow down the other lanes taking chunks from the other
CACHE_LINE_I32 = 16
CHUNKS_TAKEN = 0
CHUNKS_DONE = CACHE_LINE_I32
STEPS_DONE = 2 * CACHE_LINE_I32
# the number (from 1) of the step after whose drift a particle had moved more than half the skin,
# 0 while none has: each lane stops after that step's drift, and a lane that starts late (its
# thread woken after the other lanes went ahead) passes the earlier steps, whose chunks are done,
# and stops at the same step, not at the first one it reads the mark in
MOVED_AT_STEP = 2 * CACHE_LINE_I32 + 1


@ti.func
def kick_particle(state: ti.template(), scalars: ti.template(), i, fraction):
    """v += fraction·dt·(F/m + g); ω += fraction·dt·T/I; returns the new v."""
    duration = fraction * scalars.time_step
    velocity = state.velocity[i] + duration * (state.force[i] * state.inverse_mass[i] + scalars.gravity)
    state.velocity[i] = velocity
    state.angular_velocity[i] += duration * state.torque[i] * state.inverse_inertia[i]
    return velocity


@ti.func
def kick_drift_particle(state: ti.template(), scalars: ti.template(), i, fraction, periodic: ti.template()):
    """Kick, then x += dt·v (``periodic``: wrapped back into the domain); returns 1 if the
    particle moved more than half the skin."""
    velocity = kick_particle(state, scalars, i, fraction)
    position = state.position[i] + scalars.time_step * velocity
    moved_by = position - state.position_at_rebuild[i]
    if ti.static(periodic):
        position = wrapped_position(scalars, position)
        moved_by = minimum_image(scalars, moved_by)
    state.position[i] = position
    moved = 0
    if moved_by.norm_sqr() > scalars.half_skin_squared:
        moved = 1
    return moved


@ti.data_oriented
class StepKernels:
    """The stepping kernels of an engine (its fields, its physics' force functions); the
    neighbour list's growable buffers come as arguments."""

    def __init__(self, engine):
        self.engine = engine
        self.forces = engine.forces
        self.barrier = new_field(ti.i32, MOVED_AT_STEP + 1)

    @ti.func
    def shared_phase(self, phase_kind: ti.template(), phase, claim, n, n_chunks, fraction, time_step, step,
                     scalars: ti.template(), neighbors: ti.template(), planes: ti.template(),
                     triangles: ti.template(), tables: ti.template(), flags: ti.template()):
        """One lane's part of phase number ``phase`` (of step number ``step``, from 1) of a
        multi-step launch: do the chunks it takes (``claim``: the chunk number it holds), then
        wait until all of the phase's chunks are done. Returns the chunk number it holds for a
        later phase."""
        state, barrier = ti.static(self.engine.state, self.barrier)
        done = 0
        while claim < (phase + 1) * n_chunks:
            first = (claim - phase * n_chunks) * PARTICLES_PER_CHUNK
            for p in range(first, ti.min(first + PARTICLES_PER_CHUNK, n)):
                if ti.static(phase_kind == OWNED_PAIRS):
                    self.forces.owned_pairs(state, neighbors, tables, scalars, p, time_step)
                else:
                    if ti.static(phase_kind != KICK_DRIFT):
                        self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p, time_step)
                    if ti.static(phase_kind != GATHER):
                        if kick_drift_particle(state, scalars, p, fraction, self.forces.periodic):
                            barrier[MOVED_AT_STEP] = step
            done += 1
            claim = ti.atomic_add(barrier[CHUNKS_TAKEN], 1)
        ti.atomic_add(barrier[CHUNKS_DONE], done)  # an atomic: the chunks' writes are seen before it
        # an atomic read, so that the compiler reads the counter anew each time round
        while ti.atomic_add(barrier[CHUNKS_DONE], 0) < (phase + 1) * n_chunks:
            pass
        return claim

    @ti.kernel
    def run(self, n: ti.i32, n_steps: ti.i32, first_fraction: f64, spring_time_step: f64, n_lanes: ti.i32,
            pairs: ti.template(), triangle_index: ti.template(), mode: ti.template(), serial: ti.template()) -> ti.i32:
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
        - PARALLEL_STEPS: the same as SERIAL_STEPS on ``n_lanes`` lanes (one per CPU thread; see
          the module's docstring).
        """
        state, rows, scalars = ti.static(self.engine.state, self.engine.rows, self.engine.scalars)
        neighbors = ti.static(neighbor_arrays(rows, pairs, triangle_index))
        planes, triangles = ti.static(self.engine.planes, self.engine.triangles)
        tables, flags = ti.static(self.engine.tables, self.engine.flags)
        result = 0
        if ti.static(mode == FORCES_ONLY):
            ti.loop_config(serialize=serial)
            for p in range(n):
                self.forces.owned_pairs(state, neighbors, tables, scalars, p, spring_time_step)
            ti.loop_config(serialize=serial)
            for p in range(n):
                self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p, spring_time_step)
        elif ti.static(mode == PARALLEL_STEP):
            time_step = scalars.time_step
            flags[MOVED_TOO_FAR] = 0
            for i in range(n):
                if kick_drift_particle(state, scalars, i, first_fraction, self.forces.periodic):
                    flags[MOVED_TOO_FAR] = 1
            for p in range(n):
                if flags[MOVED_TOO_FAR] == 0:
                    self.forces.owned_pairs(state, neighbors, tables, scalars, p, time_step)
            for p in range(n):
                if flags[MOVED_TOO_FAR] == 0:
                    self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p, time_step)
            result = flags[MOVED_TOO_FAR]
        elif ti.static(mode == PARALLEL_STEPS):
            barrier = ti.static(self.barrier)
            barrier[CHUNKS_TAKEN] = 0
            barrier[CHUNKS_DONE] = 0
            barrier[STEPS_DONE] = 0
            barrier[MOVED_AT_STEP] = 0
            n_chunks = (n + PARTICLES_PER_CHUNK - 1) // PARTICLES_PER_CHUNK
            for lane in range(n_lanes * CPU_TASK_ITERATIONS):
                if lane % CPU_TASK_ITERATIONS == 0:
                    time_step = scalars.time_step
                    fraction = first_fraction
                    claim = ti.atomic_add(barrier[CHUNKS_TAKEN], 1)
                    phase = 0
                    done = 0
                    if n_steps > 0:
                        done = 1
                        claim = self.shared_phase(KICK_DRIFT, phase, claim, n, n_chunks, fraction, time_step, done,
                                                  scalars, neighbors, planes, triangles, tables, flags)
                        phase += 1
                        # read after the phase's barrier: every lane stops after the same step
                        while barrier[MOVED_AT_STEP] != done:
                            claim = self.shared_phase(OWNED_PAIRS, phase, claim, n, n_chunks, fraction, time_step,
                                                      done, scalars, neighbors, planes, triangles, tables, flags)
                            phase += 1
                            if done == n_steps:
                                claim = self.shared_phase(GATHER, phase, claim, n, n_chunks, fraction, time_step,
                                                          done, scalars, neighbors, planes, triangles, tables, flags)
                                break
                            claim = self.shared_phase(GATHER_KICK_DRIFT, phase, claim, n, n_chunks, 1.0, time_step,
                                                      done + 1, scalars, neighbors, planes, triangles, tables, flags)
                            phase += 1
                            done += 1
                    if lane == 0:
                        barrier[STEPS_DONE] = done
            result = barrier[STEPS_DONE]
            if barrier[MOVED_AT_STEP] > 0:
                result = -result
        else:
            time_step = scalars.time_step
            done = 0
            moved = 0
            ti.loop_config(serialize=True)
            for _ in range(1):  # one serial loop holding the launch's steps
                if n_steps > 0:
                    for i in range(n):
                        moved |= kick_drift_particle(state, scalars, i, first_fraction, self.forces.periodic)
                    done = 1
                    while moved == 0:
                        for p in range(n):
                            self.forces.owned_pairs(state, neighbors, tables, scalars, p, time_step)
                        if done == n_steps:
                            for p in range(n):
                                self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p,
                                                   time_step)
                            break
                        for p in range(n):  # the gather, then the next step's kick + drift
                            self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p,
                                               time_step)
                            moved |= kick_drift_particle(state, scalars, p, 1.0, self.forces.periodic)
                        done += 1
            result = done
            if moved:
                result = -done
        return result

    @ti.kernel
    def kick(self, n: ti.i32, fraction: f64, serial: ti.template()):
        """Kick of particles [0, n) (completes a step)."""
        state, scalars = ti.static(self.engine.state, self.engine.scalars)
        ti.loop_config(serialize=serial)
        for i in range(n):
            kick_particle(state, scalars, i, fraction)


class Stepper:
    """An engine's stepping kernels for one scene's neighbour list (its current buffers)."""

    def __init__(self, engine, neighbors):
        self.kernels = engine.step_kernels
        self.neighbors = neighbors

    def forces_only(self, n: int, spring_time_step: float, serial: bool):
        """The force pass on particles [0, n), springs advanced by ``spring_time_step`` (s)
        (``serial``: on one thread)."""
        neighbors = self.neighbors
        self.kernels.run(n, 0, 0.0, spring_time_step, 1, neighbors.pairs, neighbors.triangle_index, FORCES_ONLY,
                         serial)

    def step(self, n: int, fraction: float) -> bool:
        """One parallel step (first kick ``fraction`` of dt); True when the list must be rebuilt
        before the forces."""
        neighbors = self.neighbors
        return bool(self.kernels.run(n, 1, fraction, 0.0, 1, neighbors.pairs, neighbors.triangle_index,
                                     PARALLEL_STEP, False))

    def serial_steps(self, n: int, n_steps: int, first_fraction: float) -> int:
        """Up to ``n_steps`` steps on one thread (see :meth:`StepKernels.run`)."""
        neighbors = self.neighbors
        return self.kernels.run(n, n_steps, first_fraction, 0.0, 1, neighbors.pairs, neighbors.triangle_index,
                                SERIAL_STEPS, False)

    def parallel_steps(self, n: int, n_steps: int, first_fraction: float, n_lanes: int) -> int:
        """Up to ``n_steps`` steps on ``n_lanes`` CPU threads in one launch, returning as
        :meth:`serial_steps` does (see :meth:`StepKernels.run`)."""
        neighbors = self.neighbors
        return self.kernels.run(n, n_steps, first_fraction, 0.0, n_lanes, neighbors.pairs, neighbors.triangle_index,
                                PARALLEL_STEPS, False)

    def kick(self, n: int, fraction: float, serial: bool):
        """The closing half kick of particles [0, n)."""
        self.kernels.kick(n, fraction, serial)
