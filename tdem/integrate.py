"""Velocity-Verlet time integration of sphere translation and rotation (LAMMPS/LIGGGHTS
``fix nve/sphere``): half kick, drift, forces, half kick. The second half kick of one step and
the first of the next are fused into one full kick, so a step is one integration pass and one
force pass; forces are evaluated with the half-step velocities, as in LIGGGHTS.

Two ways to run the same per-particle functions:
- :meth:`VelocityVerlet.step`, one parallel launch per step (large scenes);
- :meth:`VelocityVerlet.serial_steps`, many steps in one single-threaded kernel, for small
  scenes where a parallel launch (~80 µs here) costs more than the work.
"""
import taichi as ti

f64 = ti.f64


@ti.data_oriented
class VelocityVerlet:
    """Advances a state by steps of ``time_step`` (s) under ``gravity`` (m/s²) and reports
    whether any particle moved more than half the neighbour skin (m) since the last rebuild."""

    def __init__(self, time_step: float, gravity, skin: float):
        self.time_step = float(time_step)
        self.gravity = tuple(float(g) for g in gravity)
        self.half_skin_squared = (0.5 * float(skin)) ** 2
        self.moved_too_far = ti.field(ti.i32, shape=())

    @ti.func
    def kick_particle(self, state: ti.template(), i, fraction):
        """v += fraction·dt·(F/m + g); ω += fraction·dt·T/I."""
        gravity = ti.Vector([self.gravity[0], self.gravity[1], self.gravity[2]], dt=f64)
        duration = fraction * self.time_step
        state.velocity[i] += duration * (state.force[i] * state.inverse_mass[i] + gravity)
        state.angular_velocity[i] += duration * state.torque[i] * state.inverse_inertia[i]

    @ti.func
    def kick_drift_particle(self, state: ti.template(), i, fraction):
        """Kick, then x += dt·v; returns 1 if the particle moved more than half the skin."""
        self.kick_particle(state, i, fraction)
        state.position[i] += self.time_step * state.velocity[i]
        moved = 0
        if (state.position[i] - state.position_at_rebuild[i]).norm_sqr() > self.half_skin_squared:
            moved = 1
        return moved

    @ti.kernel
    def step(self, forces: ti.template(), state: ti.template(), neighbors: ti.template(),
             pairs: ti.template(), triangle_index: ti.template(), n: ti.i32, fraction: f64) -> ti.i32:
        """One whole step in one launch: kick + drift of particles [0, n) in parallel, then,
        unless a particle moved more than half the skin, the force pass. Returns 1 when the
        forces were *not* computed because the neighbour list must be rebuilt first."""
        self.moved_too_far[None] = 0
        for i in range(n):
            if self.kick_drift_particle(state, i, fraction):
                self.moved_too_far[None] = 1
        for p in range(n):
            if self.moved_too_far[None] == 0:
                forces.owned_pairs(state, neighbors, pairs, p, forces.time_step)
        for p in range(n):
            if self.moved_too_far[None] == 0:
                forces.gather(state, neighbors, pairs, triangle_index, p, forces.time_step)
        return self.moved_too_far[None]

    @ti.kernel
    def kick(self, state: ti.template(), n: ti.i32, fraction: f64, serial: ti.template()):
        """Kick of particles [0, n) (completes a step)."""
        ti.loop_config(serialize=serial)
        for i in range(n):
            self.kick_particle(state, i, fraction)

    @ti.kernel
    def serial_steps(self, forces: ti.template(), state: ti.template(), neighbors: ti.template(),
                     pairs: ti.template(), triangle_index: ti.template(), n: ti.i32, n_steps: ti.i32,
                     first_fraction: f64) -> ti.i32:
        """Up to ``n_steps`` whole steps (kick + drift, then forces) on one thread. Stops after
        the drift of a step in which a particle moved more than half the skin, *before* that
        step's forces, and returns −(steps done); otherwise returns the steps done."""
        done = 0
        rebuild = 0
        fraction = first_fraction
        ti.loop_config(serialize=True)
        for _ in range(n_steps):
            moved = 0
            for i in range(n):
                moved |= self.kick_drift_particle(state, i, fraction)
            done += 1
            fraction = 1.0
            if moved:
                rebuild = 1
                break
            for p in range(n):
                forces.owned_pairs(state, neighbors, pairs, p, forces.time_step)
            for p in range(n):
                forces.gather(state, neighbors, pairs, triangle_index, p, forces.time_step)
        if rebuild:
            done = -done
        return done
