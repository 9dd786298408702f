"""Verification scenes with known answers (Chung & Ooi 2011, *Benchmark tests for verifying
DEM codes at particle impact level*), shared by the tests, the benchmarks and ``tdem study``.

Each scene is an ordinary case (a dict as TOML parses it), so it runs through the same
validation and solver as a user's case. Measurements step the solver and read its fields.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tdem.case import STANDARD_GRAVITY, CaseSpec, parse_case
from tdem.contact.mechanics import hertz_contact_time, hertz_max_overlap, rayleigh_time

# Impacts start this many steps before the first touch.
APPROACH_STEPS = 3


@dataclass(frozen=True)
class ElasticMaterial:
    """The elastic constants of a verification scene's sphere or wall (SI)."""

    youngs_modulus: float = 7.0e10  # Pa
    poisson_ratio: float = 0.3
    density: float = 2700.0  # kg/m³


def case_dict(duration, rayleigh_fraction, gravity, domain, materials, pairs, types, walls, particles):
    return {
        "simulation": {"name": "verification", "duration": duration,
                       "rayleigh_fraction": rayleigh_fraction, "gravity": list(gravity),
                       "domain_min": list(domain[0]), "domain_max": list(domain[1])},
        "material": materials,
        "interaction": pairs,
        "particle_type": types,
        "wall": walls,
        "particles": particles,
    }


def material_entry(name, material: ElasticMaterial):
    return {"name": name, "youngs_modulus": material.youngs_modulus,
            "poisson_ratio": material.poisson_ratio, "density": material.density}


def impact_case(target: str = "sphere", diameter: float = 0.01, speed: float = 1.0,
                restitution: float = 1.0, friction: float = 0.0, angle_deg: float = 0.0,
                rayleigh_fraction: float = 0.02, particle: ElasticMaterial = ElasticMaterial(),
                wall: ElasticMaterial = ElasticMaterial(), other_diameter: float | None = None,
                contact: dict | None = None, interaction: dict | None = None,
                charge: float = 0.0, gap: float | None = None,
                other: ElasticMaterial | None = None) -> CaseSpec:
    """A head-on or oblique impact at ``speed`` (m/s), no gravity.

    ``target = "sphere"``: two spheres (diameters ``diameter`` and ``other_diameter``) approach
    along x, each at speed/2 (relative speed ``speed``), just apart; the first is of
    ``particle``, the second of ``other`` (default: ``particle`` too).
    ``target = "wall"``: one sphere hits the plane z = 0; ``angle_deg`` is the angle of the
    incoming velocity from the wall normal (the tangential part along +x).
    ``contact`` holds ``[contact]`` keys (e.g. ``{"limit_force": True}``), ``interaction``
    more ``[[interaction]]`` keys for every pair (e.g. ``{"hamaker_constant": 1e-19}``),
    ``charge`` the particles' charge (C); ``gap`` (m) overrides the starting gap.
    """
    other_diameter = other_diameter or diameter
    radius, other_radius = 0.5 * diameter, 0.5 * other_diameter
    second = other if other is not None and target == "sphere" else particle
    time_step = rayleigh_fraction * min(
        rayleigh_time(min(radius, other_radius), particle.density, particle.youngs_modulus, particle.poisson_ratio),
        rayleigh_time(other_radius, second.density, second.youngs_modulus, second.poisson_ratio))
    if gap is None:
        gap = APPROACH_STEPS * speed * time_step  # start just apart, m
    extent = 4.0 * max(diameter, other_diameter)
    domain = ([-extent, -extent, -extent], [extent, extent, extent])
    materials = [material_entry("grain", particle)]
    types = [{"name": "a", "diameter": diameter, "material": "grain", "charge": charge}]
    pairs = [{"materials": ["grain", "grain"], "restitution": restitution, "friction": friction,
              **(interaction or {})}]
    walls = []
    if target == "sphere":
        if second != particle:
            materials.append(material_entry("other", second))
            pairs += [{"materials": [a, "other"], "restitution": restitution, "friction": friction,
                       **(interaction or {})} for a in ("grain", "other")]
        if other_diameter != diameter or second != particle:
            types.append({"name": "b", "diameter": other_diameter,
                          "material": "other" if second != particle else "grain", "charge": charge})
        particles = [
            {"particle_type": "a", "positions": [[-radius - 0.5 * gap, 0.0, 0.0]],
             "velocities": [[0.5 * speed, 0.0, 0.0]]},
            {"particle_type": types[-1]["name"], "positions": [[other_radius + 0.5 * gap, 0.0, 0.0]],
             "velocities": [[-0.5 * speed, 0.0, 0.0]]},
        ]
    elif target == "wall":
        materials.append(material_entry("wall", wall))
        pairs.append({"materials": ["grain", "wall"], "restitution": restitution, "friction": friction,
                      **(interaction or {})})
        walls = [{"name": "floor", "material": "wall",
                  "plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}}]
        angle = math.radians(angle_deg)
        velocity = [speed * math.sin(angle), 0.0, -speed * math.cos(angle)]
        particles = [{"particle_type": "a", "positions": [[0.0, 0.0, radius + gap]],
                      "velocities": [velocity]}]
        domain = ([-extent, -extent, -extent], [extent, extent, extent])
    else:
        raise ValueError(f"target must be 'sphere' or 'wall', got {target!r}")
    raw = case_dict(1.0, rayleigh_fraction, (0.0, 0.0, 0.0), domain, materials, pairs, types, walls, particles)
    raw["contact"] = dict(contact or {})
    return parse_case(raw, source=f"<impact on {target}>")


def incline_case(angle_deg: float, friction: float, diameter: float = 0.01,
                 restitution: float = 0.3, rayleigh_fraction: float = 0.2,
                 particle: ElasticMaterial = ElasticMaterial(), contact: dict | None = None,
                 interaction: dict | None = None, velocity=(0.0, 0.0, 0.0),
                 angular_velocity=(0.0, 0.0, 0.0)) -> CaseSpec:
    """A sphere resting on the plane z = 0 with gravity tilted by ``angle_deg``: the same as an
    incline of that angle, descending toward +x. ``contact``/``interaction``: more [contact]
    and [[interaction]] keys; ``velocity`` (m/s), ``angular_velocity`` (rad/s): its start."""
    angle = math.radians(angle_deg)
    g = STANDARD_GRAVITY
    radius = 0.5 * diameter
    raw = case_dict(1.0, rayleigh_fraction, (g * math.sin(angle), 0.0, -g * math.cos(angle)),
                ([-0.1, -0.1, -0.1], [10.0, 0.1, 0.1]),
                [material_entry("grain", particle), material_entry("wall", particle)],
                [{"materials": ["grain", "grain"], "restitution": restitution, "friction": friction,
                  **(interaction or {})},
                 {"materials": ["grain", "wall"], "restitution": restitution, "friction": friction,
                  **(interaction or {})}],
                [{"name": "a", "diameter": diameter, "material": "grain"}],
                [{"name": "floor", "material": "wall",
                  "plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}}],
                [{"particle_type": "a", "positions": [[0.0, 0.0, radius]], "velocities": [list(velocity)],
                  "angular_velocities": [list(angular_velocity)]}])
    raw["contact"] = dict(contact or {})
    return parse_case(raw, source="<incline>")


@dataclass
class ImpactResult:
    contact_duration: float  # s, overlap > 0, ends interpolated between steps
    max_overlap: float  # m
    max_force: float  # N, largest |F| on the first particle
    velocity_before: np.ndarray  # (n, 3) m/s
    velocity_after: np.ndarray
    angular_velocity_after: np.ndarray  # (n, 3) rad/s
    kinetic_energy_before: float  # J
    kinetic_energy_after: float
    steps_in_contact: int


def _overlap(positions, radii):
    """Overlap of the scene's contact, m: sphere–sphere if two particles, else sphere–floor."""
    if len(positions) == 2:
        return radii[0] + radii[1] - float(np.linalg.norm(positions[0] - positions[1]))
    return radii[0] - float(positions[0][2])


def measure_impact(sim, max_steps: int = 1_000_000) -> ImpactResult:
    """Step an :func:`impact_case` scene through one contact and measure it."""
    def read():
        data = sim.particles(["position", "velocity", "angular_velocity", "force", "particle_id"])
        order = np.argsort(data["particle_id"])
        return {key: value[order] for key, value in data.items()}

    by_id = sim.state.to_numpy(["radius", "particle_id"])
    radii = by_id["radius"][np.argsort(by_id["particle_id"])]
    start = read()
    energy_before = sim.kinetic_energy()
    previous = _overlap(start["position"], radii)
    started = ended = None
    max_overlap = max_force = 0.0
    steps_in_contact = 0
    dt = sim.time_step
    for _ in range(max_steps):
        sim.advance(1)
        now = read()
        overlap = _overlap(now["position"], radii)
        if overlap > 0.0:
            steps_in_contact += 1
            max_overlap = max(max_overlap, overlap)
            max_force = max(max_force, float(np.linalg.norm(now["force"][0])))
            if started is None:
                started = sim.time - dt * overlap / (overlap - previous)
        elif started is not None:
            ended = sim.time - dt * overlap / (overlap - previous)
            break
        previous = overlap
    if ended is None:
        raise RuntimeError("the contact did not end within max_steps")
    sim.advance(2)
    after = read()
    return ImpactResult(ended - started, max_overlap, max_force, start["velocity"], after["velocity"],
                        after["angular_velocity"], energy_before, sim.kinetic_energy(), steps_in_contact)


def hertz_impact_theory(sim) -> dict:
    """Elastic Hertz head-on impact of the scene's particles at their initial relative normal
    speed: contact duration (s), maximum overlap (m), maximum force (N). It reads Y*, R* and m*
    from the scene's own pair tables; tests/test_impact.py holds it to a reference written from
    the case's inputs."""
    scene = sim.scene
    radii = scene.type_radius[scene.initial_type]
    masses = scene.type_mass[scene.initial_type]
    if len(radii) == 2:
        radius = radii[0] * radii[1] / (radii[0] + radii[1])
        mass = masses[0] * masses[1] / (masses[0] + masses[1])
        speed = float(np.linalg.norm(scene.initial_velocity[0] - scene.initial_velocity[1]))
        youngs = scene.type_pairs.effective_youngs[scene.initial_type[0], scene.initial_type[1]]
    else:
        radius, mass = radii[0], masses[0]
        speed = float(abs(scene.initial_velocity[0][2]))
        youngs = scene.wall_pairs.effective_youngs[0, scene.initial_type[0]]
    overlap = hertz_max_overlap(mass, radius, youngs, speed)
    return {"contact_duration": hertz_contact_time(mass, radius, youngs, speed),
            "max_overlap": overlap,
            "max_force": 4.0 / 3.0 * youngs * math.sqrt(radius) * overlap ** 1.5,
            "effective_youngs": youngs, "effective_radius": radius, "effective_mass": mass,
            "speed": speed}
