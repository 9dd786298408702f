"""Sustained contacts: rolling and sliding on an incline, friction that holds across
neighbour-list rebuilds, a stiff bed at rest, and free flight under gravity."""
import math

import numpy as np
import pytest

from tdem.case import parse_case
from tdem.run.simulation import Simulation
from tdem.study.verification import ElasticMaterial, incline_case
from scenes import lattice_bed_case
from tolerances import COORDINATE_ROUND_OFF_M

G = 9.81  # m/s²


def downhill_acceleration(sim, settle_time=0.01, measure_time=0.05):
    """Mean acceleration along +x (m/s²) between settle_time and settle_time + measure_time,
    and the slip speed v_x − ω_y R at the end (m/s)."""
    sim.advance(int(settle_time / sim.time_step))
    start_time, start_speed = sim.time, sim.particles(["velocity"])["velocity"][0, 0]
    sim.advance(int(measure_time / sim.time_step))
    data = sim.particles(["velocity", "angular_velocity", "radius"])
    acceleration = (data["velocity"][0, 0] - start_speed) / (sim.time - start_time)
    slip = data["velocity"][0, 0] - data["angular_velocity"][0, 1] * data["radius"][0]
    return acceleration, slip


def test_sphere_rolls_down_an_incline_without_slipping():
    angle, friction = math.radians(20.0), 0.5  # μ ≥ 2/7 tan θ = 0.104: rolling
    sim = Simulation(incline_case(20.0, friction))
    acceleration, slip = downhill_acceleration(sim)
    # 1.3e-6 measured: the contact's elastic sag still rings (a moment of inertia of 0.41 m r²
    # instead of 0.4 would be 7e-3 off)
    assert acceleration == pytest.approx(5.0 / 7.0 * G * math.sin(angle), rel=1e-5, abs=0)
    speed = sim.particles(["velocity"])["velocity"][0, 0]
    assert abs(slip) < 2e-5 * speed  # 2.3e-6 measured: the contact's sag still rings


def test_sphere_slides_down_an_incline_when_friction_is_too_low():
    angle, friction = math.radians(30.0), 0.1  # μ < 2/7 tan θ = 0.165: sliding
    sim = Simulation(incline_case(30.0, friction))
    acceleration, slip = downhill_acceleration(sim)
    # 6.8e-13 measured: a sliding contact's force is constant, so the speed grows linearly
    assert acceleration == pytest.approx(G * (math.sin(angle) - friction * math.cos(angle)), rel=1e-11, abs=0)
    assert slip > 0.1  # slides: the surface moves faster than rolling would allow


def squeezed_row(count, squeeze=1.0e-6, friction=0.5):
    """``count`` touching spheres (d = 10 mm) in a row along x between two vertical plane walls
    that overlap the outer spheres by ``squeeze`` (m); gravity along −z.

    One sphere is held by friction alone: it cannot roll, since rolling at one wall would slip
    at the other. Three spheres roll down together: the outer ones roll on the walls and drive
    the middle one through the tangential springs of the two particle–particle contacts."""
    diameter, radius = 0.01, 0.005
    half_width = count * radius
    positions = [[-half_width + radius + k * diameter, 0.0, 0.0] for k in range(count)]
    raw = {
        "simulation": {"duration": 1.0, "gravity": [0.0, 0.0, -G],
                       "domain_min": [-0.05, -0.05, -0.05], "domain_max": [0.05, 0.05, 0.05]},
        "material": [{"name": "grain", "youngs_modulus": 7e10, "poisson_ratio": 0.3, "density": 2700.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": friction}],
        "particle_type": [{"name": "a", "diameter": diameter, "material": "grain"}],
        "wall": [{"name": "left", "material": "grain",
                  "plane": {"point": [-half_width + squeeze, 0, 0], "normal": [1, 0, 0]}},
                 {"name": "right", "material": "grain",
                  "plane": {"point": [half_width - squeeze, 0, 0], "normal": [-1, 0, 0]}}],
        "particles": [{"particle_type": "a", "positions": positions}],
    }
    return Simulation(parse_case(raw))


def positions_by_id(sim):
    data = sim.particles(["position", "particle_id"])
    return data["position"][np.argsort(data["particle_id"])]


def run_with_rebuilds(sim, rebuilds, steps_between, forget=None):
    """Advance, forcing a neighbour rebuild every ``steps_between`` steps; ``forget(sim)``, if
    given, wipes contact histories after each rebuild (the control that must fail)."""
    for _ in range(rebuilds):
        sim.advance(steps_between)
        sim.rebuild_neighbors()
        if forget:
            forget(sim)
    sim.advance(steps_between)


def test_friction_holds_a_sphere_between_walls_across_many_rebuilds():
    sim = squeezed_row(1)
    sim.advance(int(0.005 / sim.time_step))  # settle the squeeze and the elastic sag
    start = positions_by_id(sim)[0, 2]
    rebuilds_before = sim.neighbors.rebuilds
    run_with_rebuilds(sim, rebuilds=200, steps_between=50)
    assert sim.neighbors.rebuilds - rebuilds_before == 200
    # the tangential springs carry the weight with an elastic sag of ~1e-9 m; with the
    # history kept there is no creep at all (0 measured)
    assert abs(start - positions_by_id(sim)[0, 2]) <= COORDINATE_ROUND_OFF_M

    # control: losing the wall histories lets the sphere creep down a spring deflection a time
    control = squeezed_row(1)
    control.advance(int(0.005 / control.time_step))
    start = positions_by_id(control)[0, 2]
    run_with_rebuilds(control, rebuilds=200, steps_between=50,
                      forget=lambda s: s.state.wall_history.fill(0.0))
    assert start - positions_by_id(control)[0, 2] > 1e-8


def test_pair_histories_survive_neighbour_rebuilds_exactly():
    """Three spheres rolling down between walls: forcing 200 rebuilds must not change the
    motion at all (each row sums at most two pair forces, so the sums are order-independent
    and the trajectories are bit-identical when the histories are carried over exactly)."""
    steps = 50
    reference = squeezed_row(3)
    for _ in range(201):
        reference.advance(steps)
    rebuilt = squeezed_row(3)
    run_with_rebuilds(rebuilt, rebuilds=200, steps_between=steps)
    assert rebuilt.neighbors.rebuilds >= 200 + reference.neighbors.rebuilds
    fallen = -positions_by_id(reference)[1, 2]
    assert fallen > 1e-4  # the row rolls down: the springs are loaded
    assert np.array_equal(positions_by_id(rebuilt), positions_by_id(reference))

    control = squeezed_row(3)
    run_with_rebuilds(control, rebuilds=200, steps_between=steps,
                      forget=lambda s: s.neighbors.pairs.history.fill(0.0))
    # each lost spring lets the contact slip by about its elastic deflection (~1e-10 m)
    assert np.abs(positions_by_id(control) - positions_by_id(reference)).max() > 1e-9


def test_a_stiff_bed_at_the_automatic_step_stays_at_rest():
    """The thesis' materials (E = 700 GPa spheres, 7000 GPa walls) in a 510-sphere fcc bed at
    dt = 0.2 T_R: after the bed has taken up its elastic sag (5000 steps), kinetic energy falls
    from 3e-11 J to 1e-31 J in 10⁵ steps. Sampled every 1000 steps it may rise from one sample
    to the next (the contacts hand elastic energy back: 23 of 100 samples do, by up to 6.7×)
    but never above an earlier sample's level: the step adds no energy."""
    sim = Simulation(lattice_bed_case("fcc", columns=7, layers=12,
                                      particle=ElasticMaterial(7e11, 0.3, 2700.0),
                                      wall=ElasticMaterial(7e12, 0.3, 7800.0),
                                      restitution=0.15, friction=0.2))
    assert sim.n_particles >= 500
    assert sim.scene.step.rayleigh_fraction == 0.2
    start = sim.particles(["position", "particle_id"])
    sim.advance(5000)
    energies = [sim.kinetic_energy()]
    for _ in range(100):
        sim.advance(1000)
        energies.append(sim.kinetic_energy())
    energies = np.asarray(energies)
    floor = 1e-15 * energies[0]  # round-off level
    running_max = np.maximum.accumulate(energies)
    assert np.all((energies[1:] <= running_max[:-1]) | (energies[1:] < floor))
    assert energies[-10:].max() < 1e-19 * energies[0]  # 4e-21 of the start measured
    end = sim.particles(["position", "particle_id"])
    moved = np.linalg.norm(end["position"][np.argsort(end["particle_id"])]
                           - start["position"][np.argsort(start["particle_id"])], axis=1)
    assert moved.max() < 1e-4 * 0.01
    assert sim.max_overlap_ratio() < 1e-4
    assert sim.n_particles == 510 and not sim.removed


def test_free_fall_follows_the_parabola_and_a_particle_leaving_the_domain_is_removed():
    raw = {
        "simulation": {"duration": 1.0, "gravity": [0.0, 0.0, -G],
                       "domain_min": [-0.1, -0.1, -0.1], "domain_max": [0.1, 0.1, 0.1]},
        "material": [{"name": "grain", "youngs_modulus": 7e10, "poisson_ratio": 0.3, "density": 2700.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": 0.5}],
        "particle_type": [{"name": "a", "diameter": 0.01, "material": "grain"}],
        "particles": [{"particle_type": "a", "positions": [[0, 0, 0.05], [0.05, 0, 0]],
                       "velocities": [[0.1, 0, 0.5], [0, 0, 0]], "angular_velocities": [[0, 3.0, 0], [0, 0, 0]]}],
    }
    sim = Simulation(parse_case(raw))
    steps = int(0.1 / sim.time_step)
    sim.advance(steps)
    t = sim.time
    data = sim.particles(["position", "velocity", "angular_velocity", "particle_id"])
    first = np.nonzero(data["particle_id"] == 0)[0][0]
    expected = np.array([0.1 * t, 0.0, 0.05 + 0.5 * t - 0.5 * G * t * t])
    # velocity Verlet is exact for a constant force: 2.0e-14 m of round-off after 0.1 s (measured)
    assert np.allclose(data["position"][first], expected, rtol=0, atol=2e-13)
    assert np.allclose(data["angular_velocity"][first], [0, 3.0, 0], rtol=0, atol=0)  # no torque: unchanged
    # the second particle falls 0.1 m below the domain floor at t = sqrt(2·0.1/g) ≈ 0.143 s
    sim.advance(int(0.1 / sim.time_step))
    assert sim.n_particles == 1
    assert len(sim.removed) == 1 and sim.removed[0]["id"] == 1
    assert sim.removed[0]["position"][2] < -0.1
    assert 0.142 < sim.removed[0]["time"] < 0.2
