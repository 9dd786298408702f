"""Scenes the tests and benchmarks share (not part of the installed package): lattice beds at
rest in plane or mesh boxes, a cohesive powder pour, a gas of two sizes (many rebuilds), and the
ridge of two triangles a sphere bounces off (the mesh-seam check). Each is an ordinary case, run through the same validation
and solver as a user's. Lengths m, velocities m/s.

Benchmarks import it with ``tests/`` on their path.
"""
from __future__ import annotations

import math

import numpy as np

from tdem.case import CaseSpec, parse_case
from tdem.study.verification import ElasticMaterial, case_dict, material_entry


def lattice_positions(kind: str, columns: int, layers: int, diameter: float) -> np.ndarray:
    """Touching spheres on a lattice standing on z = 0 in the box [−d/2, (columns − ½) d]²:
    ``cubic`` (simple cubic, coordination 6) or ``fcc`` (square layers stacked in the hollows,
    ABAB with spacing d/√2: face-centred cubic, coordination 12, stable under gravity)."""
    radius = 0.5 * diameter
    points = []
    if kind == "cubic":
        for k in range(layers):
            for j in range(columns):
                for i in range(columns):
                    points.append((i * diameter, j * diameter, radius + k * diameter))
    elif kind == "fcc":
        spacing = diameter / math.sqrt(2.0)
        for k in range(layers):
            shift = 0.5 * diameter if k % 2 else 0.0
            count = columns - 1 if k % 2 else columns
            for j in range(count):
                for i in range(count):
                    points.append((shift + i * diameter, shift + j * diameter, radius + k * spacing))
    else:
        raise ValueError(f"kind must be 'cubic' or 'fcc', got {kind!r}")
    return np.asarray(points)


def lattice_bed_case(kind: str = "fcc", columns: int = 7, layers: int = 12, diameter: float = 0.01,
                     particle: ElasticMaterial = ElasticMaterial(), wall: ElasticMaterial = ElasticMaterial(),
                     restitution: float = 0.3, friction: float = 0.5,
                     rayleigh_fraction: float = 0.2, duration: float = 1.0,
                     walls: str = "plane") -> CaseSpec:
    """A bed of touching spheres (see :func:`lattice_positions`) in a box of five walls that
    touch the outer spheres, under gravity: plane walls, or (``walls = "mesh"``) the same box
    as an open-top triangle mesh."""
    radius = 0.5 * diameter
    positions = lattice_positions(kind, columns, layers, diameter)
    low, high = -radius, (columns - 0.5) * diameter
    top = float(positions[:, 2].max()) + diameter
    planes = [("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
              ("x_min", (low, 0.0, 0.0), (1.0, 0.0, 0.0)), ("x_max", (high, 0.0, 0.0), (-1.0, 0.0, 0.0)),
              ("y_min", (0.0, low, 0.0), (0.0, 1.0, 0.0)), ("y_max", (0.0, high, 0.0), (0.0, -1.0, 0.0))]
    raw = case_dict(duration, rayleigh_fraction, (0.0, 0.0, -9.81),
                ([low - diameter, low - diameter, -diameter], [high + diameter, high + diameter, top + diameter]),
                [material_entry("grain", particle), material_entry("wall", wall)],
                [{"materials": ["grain", "grain"], "restitution": restitution, "friction": friction},
                 {"materials": ["grain", "wall"], "restitution": restitution, "friction": friction}],
                [{"name": "grain", "diameter": diameter, "material": "grain"}],
                [{"name": name, "material": "wall", "plane": {"point": list(point), "normal": list(normal)}}
                 for name, point, normal in planes] if walls == "plane" else
                [{"name": "box", "material": "wall", "builder": "box",
                  "builder_params": {"x_min": low, "x_max": high, "y_min": low, "y_max": high,
                                     "wall_heights": top + diameter}}],
                [{"particle_type": "grain", "positions": positions.tolist()}])
    raw["simulation"]["name"] = f"{kind}_bed"
    return parse_case(raw, source=f"<{kind} bed>")


def fine_powder_pour_case(diameter: float, hamaker_constant: float, columns: int = 6, layers: int = 6,
                          seed: int = 1, youngs_modulus: float = 1e7) -> CaseSpec:
    """Spheres of one ``diameter`` (m) falling from a jittered loose cubic lattice (spacing 1.5 d,
    ``columns``² × ``layers``) into a square box of plane walls (side 1.5 d · columns), with van
    der Waals attraction of Hamaker constant ``hamaker_constant`` (J; 0: none) — the scene of the
    thesis' Figure 3 (Yang et al. 2000: porosity rises as size falls below ~100 µm). Everything
    scales with d, so without cohesion the bed is the same at every size; soft grains
    (``youngs_modulus``, Pa) keep the step long. Runs until settled."""
    rng = np.random.default_rng(seed)
    spacing = 1.5 * diameter
    side = spacing * columns
    grid = np.arange(columns) * spacing + 0.5 * spacing
    positions = [[x, y, 0.75 * diameter + spacing * layer] for layer in range(layers) for x in grid for y in grid]
    positions = np.asarray(positions) + rng.uniform(-0.2, 0.2, size=(len(positions), 3)) * diameter
    fall_speed = math.sqrt(2.0 * 9.81 * spacing * layers)
    velocities = rng.normal(0.0, 0.05 * fall_speed, size=positions.shape)
    grain = ElasticMaterial(youngs_modulus, 0.3, 2500.0)
    interaction = {"restitution": 0.3, "friction": 0.3}
    if hamaker_constant > 0.0:
        interaction["hamaker_constant"] = hamaker_constant
    walls = [{"name": name, "material": "grain", "plane": {"point": point, "normal": normal}}
             for name, point, normal in (
                 ("floor", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), ("x0", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
                 ("x1", [side, 0.0, 0.0], [-1.0, 0.0, 0.0]), ("y0", [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
                 ("y1", [0.0, side, 0.0], [0.0, -1.0, 0.0]))]
    height = spacing * (layers + 2)
    raw = case_dict(20.0 * math.sqrt(2.0 * height / 9.81), 0.2, (0.0, 0.0, -9.81),
                ([-diameter, -diameter, -diameter], [side + diameter, side + diameter, height]),
                [material_entry("grain", grain)], [{"materials": ["grain", "grain"], **interaction}],
                [{"name": "powder", "diameter": diameter, "material": "grain"}], walls,
                [{"particle_type": "powder", "positions": positions.tolist(), "velocities": velocities.tolist()}])
    raw["simulation"]["stop_when_settled"] = True
    raw["contact"] = {"cohesion": "van_der_waals"} if hamaker_constant > 0.0 else {}
    return parse_case(raw, source=f"<fine powder pour, d = {diameter:g} m>")


# The seam test of the mesh contact rule (tests/test_mesh_contact_rule.py, bench/seam_liggghts.py):
# a sphere of this diameter (m), E = 700 MPa on a 7 GPa wall, e = 1, μ = 0, no gravity, falling at
# RIDGE_IMPACT_SPEED onto a convex ridge RIDGE_OFFSET beside it (or onto the ridge itself).
RIDGE_SPHERE_DIAMETER = 0.02
RIDGE_IMPACT_SPEED = 1.0  # m/s
RIDGE_OFFSET = 0.0005  # m, from the ridge along the face
RIDGE_START_GAP = 1e-4  # m, between the sphere and the surface at the start
RIDGE_ANGLES = (7.5, 30.0, 90.0)  # degrees between the faces' normals: Model C–F's semicircle facets, sharper
RIDGE_PLACES = ("beside the ridge over the owner's face", "beside the ridge over the other face", "on the ridge")
RIDGE_SPACING = 0.15  # m between the scene's ridges along x


def ridge_mesh(angle_deg: float, origin, length: float = 0.06, width: float = 0.06):
    """Two planar faces of two triangles each meeting in a convex ridge along y through
    ``origin``, each tilted down by half of ``angle_deg``: face A (x < 0, triangles 0 and 1, which
    own the ridge) and face B (x > 0). Returns (vertices, faces, (down_a, normal_a), (down_b,
    normal_b)): each face's direction away from the ridge and its unit normal."""
    half = math.radians(angle_deg) / 2
    down_a = np.array([-math.cos(half), 0.0, -math.sin(half)])
    down_b = np.array([math.cos(half), 0.0, -math.sin(half)])
    o, y = np.asarray(origin, dtype=float), np.array([0.0, width / 2, 0.0])
    vertices = np.array([o - y, o + y, o + length * down_a - y, o + length * down_a + y,
                         o + length * down_b - y, o + length * down_b + y])
    faces = np.array([[0, 2, 3], [0, 3, 1], [0, 1, 5], [0, 5, 4]])
    normal_a = np.array([-math.sin(half), 0.0, math.cos(half)])
    normal_b = np.array([math.sin(half), 0.0, math.cos(half)])
    return vertices, faces, (down_a, normal_a), (down_b, normal_b)


def ridge_bounce_case(folder, rayleigh_fraction: float = 0.02):
    """Nine bounces in one scene, a ridge each (meshes written to ``folder`` as OBJ): every angle
    of RIDGE_ANGLES at every place of RIDGE_PLACES (beside the ridge on either face, where the
    closest point is on that face, so the sphere must leave along its normal; on the ridge from a
    direction inside the ridge's own region, half-way between the bisector and face A's normal,
    so it must leave along that direction). Returns (case, [(angle, place, exit direction)])."""
    import trimesh
    from pathlib import Path

    folder = Path(folder)
    radius = 0.5 * RIDGE_SPHERE_DIAMETER
    walls, positions, velocities, expected = [], [], [], []
    for angle in RIDGE_ANGLES:
        for place in RIDGE_PLACES:
            origin = np.array([RIDGE_SPACING * len(walls), 0.0, 0.0])
            vertices, faces, (down_a, normal_a), (down_b, normal_b) = ridge_mesh(angle, origin)
            path = folder / f"ridge{len(walls)}.obj"
            trimesh.Trimesh(vertices, faces, process=False).export(path, digits=17)
            walls.append({"name": f"ridge{len(walls)}", "material": "wall", "mesh": str(path)})
            if place == RIDGE_PLACES[2]:
                tilt = math.radians(angle) / 4
                direction, touch = np.array([-math.sin(tilt), 0.0, math.cos(tilt)]), origin
            elif place == RIDGE_PLACES[0]:
                direction, touch = normal_a, origin + RIDGE_OFFSET * down_a
            else:
                direction, touch = normal_b, origin + RIDGE_OFFSET * down_b
            positions.append((touch + (radius + RIDGE_START_GAP) * direction).tolist())
            velocities.append((-RIDGE_IMPACT_SPEED * direction).tolist())
            expected.append((angle, place, direction))
    grain = {"name": "grain", "youngs_modulus": 7e8, "poisson_ratio": 0.3, "density": 2500.0}
    wall = {"name": "wall", "youngs_modulus": 7e9, "poisson_ratio": 0.3, "density": 2500.0}
    pairs = [{"materials": ["grain", "grain"], "restitution": 1.0, "friction": 0.0},
             {"materials": ["grain", "wall"], "restitution": 1.0, "friction": 0.0}]
    types = [{"name": "ball", "diameter": RIDGE_SPHERE_DIAMETER, "material": "grain"}]
    domain = ([-0.1, -0.1, -0.1], [RIDGE_SPACING * len(walls), 0.1, 0.1])
    particles = [{"particle_type": "ball", "positions": positions, "velocities": velocities}]
    duration = 6e-4  # s: 0.1 ms to the surface, ~0.3 ms in contact, then away
    raw = case_dict(duration, rayleigh_fraction, (0.0, 0.0, 0.0), domain, [grain, wall], pairs, types, walls, particles)
    raw["contact"] = {"history_rotation": "project"}  # as LIGGGHTS (no friction here: no effect)
    return parse_case(raw, source=str(folder / "ridges.toml")), expected


def exit_errors(velocities, expected):
    """Per bounce of :func:`ridge_bounce_case`: (angle, place, |v| − v₀ in m/s, degrees off the
    expected exit direction), velocities by particle id."""
    rows = []
    for (angle, place, direction), velocity in zip(expected, velocities):
        speed = float(np.linalg.norm(velocity))
        off = math.degrees(math.acos(min(1.0, max(-1.0, float(velocity @ direction) / speed))))
        rows.append((angle, place, speed - RIDGE_IMPACT_SPEED, off))
    return rows


def random_binary_gas(n_small=600, n_large=12, small=0.005, large=0.02, box=0.12, seed=3, skin=None):
    """Non-overlapping spheres of two sizes (ratio 4) at random in a box, random velocities."""
    rng = np.random.default_rng(seed)
    positions, diameters = [], []
    for count, diameter in ((n_large, large), (n_small, small)):
        placed = 0
        while placed < count:
            candidate = rng.uniform(-box / 2 + diameter, box / 2 - diameter, 3)
            if all(np.linalg.norm(candidate - p) > 0.5 * (diameter + d) for p, d in zip(positions, diameters)):
                positions.append(candidate)
                diameters.append(diameter)
                placed += 1
    positions = np.asarray(positions)
    is_large = np.asarray(diameters) == large
    raw = {
        "simulation": {"duration": 1.0, "gravity": [0, 0, 0], "domain_min": [-box, -box, -box],
                       "domain_max": [box, box, box]},
        "material": [{"name": "grain", "youngs_modulus": 1e8, "poisson_ratio": 0.3, "density": 2700.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.5}],
        "particle_type": [{"name": "large", "diameter": large, "material": "grain"},
                          {"name": "small", "diameter": small, "material": "grain"}],
        "particles": [
            {"particle_type": "large", "positions": positions[is_large].tolist(),
             "velocities": rng.normal(0, 0.5, (int(is_large.sum()), 3)).tolist()},
            {"particle_type": "small", "positions": positions[~is_large].tolist(),
             "velocities": rng.normal(0, 0.5, (int((~is_large).sum()), 3)).tolist()},
        ],
    }
    if skin is not None:
        raw["simulation"]["neighbor_skin"] = skin
    return parse_case(raw)
