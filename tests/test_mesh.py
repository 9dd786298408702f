"""Triangle-mesh walls behave like the planes they stand for: one contact per geometric
contact at shared edges and vertices, seamless rolling, the same rebounds as a box of planes,
correct normals at convex edges and corners, and no tunnelling through thin plates."""

import numpy as np
import pytest
import trimesh

from tdem.case import CaseError, parse_case
from tdem.run.simulation import Simulation
from tolerances import COORDINATE_ROUND_OFF_M, ROUND_OFF

DIAMETER, RADIUS = 0.01, 0.005
IMPACT_SPEED = 20.0  # m/s, onto the thin plate
MATERIAL = {"name": "grain", "youngs_modulus": 7e10, "poisson_ratio": 0.3, "density": 2700.0}


def grid_mesh(path, half_width=0.1, cells=10):
    """A flat square z = 0 of (2·cells²) triangles, written as OBJ: seams every 2·half/cells."""
    xs = np.linspace(-half_width, half_width, cells + 1)
    vertices = np.array([[x, y, 0.0] for y in xs for x in xs])
    faces = []
    for j in range(cells):
        for i in range(cells):
            a = j * (cells + 1) + i
            faces += [[a, a + 1, a + cells + 2], [a, a + cells + 2, a + cells + 1]]
    trimesh.Trimesh(vertices, np.array(faces), process=False).export(path)
    return path


def scene(walls, positions, velocities=None, spins=None, gravity=(0.0, 0.0, -9.81), restitution=0.5,
          friction=0.5, source="case.toml", material=MATERIAL, rayleigh_fraction=0.2, domain=0.2):
    raw = {
        "simulation": {"duration": 1.0, "gravity": list(gravity), "rayleigh_fraction": rayleigh_fraction,
                       "domain_min": [-domain] * 3, "domain_max": [domain] * 3},
        "material": [material],
        "interaction": [{"materials": ["grain", "grain"], "restitution": restitution, "friction": friction}],
        "particle_type": [{"name": "a", "diameter": DIAMETER, "material": "grain"}],
        "wall": walls,
        "particles": [{"particle_type": "a", "positions": positions,
                       "velocities": velocities or [[0, 0, 0]] * len(positions),
                       "angular_velocities": spins or [[0, 0, 0]] * len(positions)}],
    }
    return Simulation(parse_case(raw, source=source))


def floor_plane(name="floor", point=(0, 0, 0), normal=(0, 0, 1)):
    return {"name": name, "material": "grain", "plane": {"point": list(point), "normal": list(normal)}}


def first(sim, name):
    data = sim.particles([name, "particle_id"])
    return data[name][np.argsort(data["particle_id"])]


@pytest.mark.parametrize("where", ["face", "shared edge", "shared vertex", "diagonal edge"])
def test_a_sphere_on_a_flat_mesh_feels_exactly_the_force_of_a_plane(tmp_path, where):
    grid_mesh(tmp_path / "flat.obj")  # seams every 20 mm at x, y = 0, ±0.02, ... and diagonals
    x, y = {"face": (0.013, 0.004), "shared edge": (0.0, 0.01), "shared vertex": (0.02, 0.02),
            "diagonal edge": (0.01, 0.01)}[where]
    position = [[x, y, RADIUS - 1e-6]]  # pressed 1 µm into the floor
    on_mesh = scene([{"name": "flat", "material": "grain", "mesh": "flat.obj"}], position,
                    source=str(tmp_path / "case.toml"))
    on_plane = scene([floor_plane()], position)
    force_mesh, force_plane = first(on_mesh, "force")[0], first(on_plane, "force")[0]
    # the same arithmetic on a face, an edge or a vertex: 0 to 3.9e-16 of the force measured
    assert np.linalg.norm(force_mesh - force_plane) <= ROUND_OFF * np.linalg.norm(force_plane)
    assert np.count_nonzero(on_mesh.state.mesh_triangle.to_numpy()[0] >= 0) == 1  # one contact


def test_rolling_across_many_seams_is_the_same_as_rolling_on_a_plane(tmp_path):
    """A sphere rolling without slip at 0.5 m/s crosses ~10 seams of a finely triangulated floor
    (diagonals included): its speed and height follow the roll on a plane, no jump at any seam."""
    grid_mesh(tmp_path / "flat.obj", half_width=0.1, cells=10)
    speed = 0.5
    start = dict(positions=[[-0.09, -0.0137, RADIUS]], velocities=[[speed, 0.3 * speed, 0]],
                 spins=[[-0.3 * speed / RADIUS, speed / RADIUS, 0]])
    on_mesh = scene([{"name": "flat", "material": "grain", "mesh": "flat.obj"}], **start,
                    source=str(tmp_path / "case.toml"))
    on_plane = scene([floor_plane()], **start)
    on_mesh.advance(int(0.002 / on_mesh.time_step))  # the initial sag settles
    on_plane.advance(int(0.002 / on_plane.time_step))
    reference_speed = np.linalg.norm(first(on_plane, "velocity")[0])
    steps = int(0.3 / on_mesh.time_step) // 300
    for _ in range(300):
        on_mesh.advance(steps)
        on_plane.advance(steps)
        velocity_mesh, velocity_plane = first(on_mesh, "velocity")[0], first(on_plane, "velocity")[0]
        # measured over the roll: velocities 4.9e-16 of the speed apart, heights equal, and the
        # speed 4.8e-11 from its value at the start (the plane's own roll)
        assert np.linalg.norm(velocity_mesh - velocity_plane) < ROUND_OFF * reference_speed
        assert abs(np.linalg.norm(velocity_mesh) - reference_speed) < 5e-10 * reference_speed
        assert abs(first(on_mesh, "position")[0, 2] - first(on_plane, "position")[0, 2]) <= COORDINATE_ROUND_OFF_M
    travelled = first(on_mesh, "position")[0, 0] + 0.09
    assert travelled > 0.14  # crossed at least 7 grid lines along x


def box_walls_as_planes(low, high):
    walls = []
    for axis in range(3):
        for side, value, sign in (("min", low[axis], 1.0), ("max", high[axis], -1.0)):
            normal = [0.0, 0.0, 0.0]
            normal[axis] = sign
            point = [0.0, 0.0, 0.0]
            point[axis] = value
            walls.append({"name": f"{'xyz'[axis]}_{side}", "material": "grain",
                          "plane": {"point": point, "normal": normal}})
    return walls


def rebound(sim, steps):
    sim.advance(steps)
    return first(sim, "velocity")[0]


@pytest.mark.parametrize("direction", [(0.5, 0.2, -1.0), (-1.0, 0.0, -1.0), (-1.0, -1.0, -1.0)],
                         ids=["face", "edge", "corner"])
def test_a_closed_mesh_box_rebounds_a_sphere_like_a_box_of_planes(direction):
    """From inside a closed box (12 triangles) the sphere hits a face, the edge between two
    faces, or a corner of three: the rebound equals that of six planes to round-off."""
    low, high = [-0.03, -0.03, 0.0], [0.03, 0.03, 0.06]
    direction = np.asarray(direction) / np.linalg.norm(direction)
    kind = "face" if direction[0] > 0 else ("edge" if direction[1] == 0 else "corner")
    target = np.array({"face": [0.0, 0.0, 0.0], "edge": [-0.03, 0.0, 0.0], "corner": [-0.03, -0.03, 0.0]}[kind])
    touching = target + RADIUS * np.array([target[0] != 0, target[1] != 0, 1.0])  # centre at first touch
    start = touching - direction * 0.002
    common = dict(positions=[start.tolist()], velocities=[(2.0 * direction).tolist()], gravity=(0, 0, 0),
                  friction=0.3, restitution=0.5)
    mesh = scene([{"name": "box", "material": "grain", "builder": "closed_box",
                   "builder_params": {"bounds_min": low, "bounds_max": high}}], **common)
    planes = scene(box_walls_as_planes(low, high), **common)
    steps = int(0.003 / mesh.time_step)
    velocity_mesh, velocity_planes = rebound(mesh, steps), rebound(planes, steps)
    assert np.dot(velocity_planes, direction) < 0  # it did rebound
    # measured: velocities 6.6e-16 (face), 1.1e-16 (edge), 8.4e-14 (corner) of the speed apart; spins
    # 1.7e-13, 4.6e-14 and 2.9e-11 rad/s apart (the edge's and corner's spin itself is round-off,
    # 1e-8 rad/s), against the scale speed / radius = 400 rad/s
    assert np.linalg.norm(velocity_mesh - velocity_planes) < 1e-12 * np.linalg.norm(velocity_planes)
    spin_mesh, spin_planes = first(mesh, "angular_velocity")[0], first(planes, "angular_velocity")[0]
    assert np.linalg.norm(spin_mesh - spin_planes) <= 1e-12 * 2.0 / RADIUS


@pytest.mark.parametrize("feature", ["edge", "corner"])
def test_at_a_convex_edge_or_corner_the_force_points_from_the_closest_point_to_the_centre(feature):
    """From outside a closed box, a sphere hits its edge (or corner) off the bisector: the
    contact force is along the line from the edge (corner) point to the sphere centre."""
    low, high = [-0.03, -0.03, -0.03], [0.03, 0.03, 0.03]
    corner = np.array([0.03, 0.0, 0.03]) if feature == "edge" else np.array([0.03, 0.03, 0.03])
    outward = np.array([0.6, 0.0, 0.8]) if feature == "edge" else np.array([0.5, 0.6, 0.62])
    outward /= np.linalg.norm(outward)
    position = corner + (RADIUS - 1e-6) * outward  # 1 µm overlap with the edge/corner point
    sim = scene([{"name": "box", "material": "grain", "builder": "closed_box",
                  "builder_params": {"bounds_min": low, "bounds_max": high}}],
                [position.tolist()], gravity=(0, 0, 0))
    force = first(sim, "force")[0]
    assert np.count_nonzero(sim.state.mesh_triangle.to_numpy()[0] >= 0) == 1
    assert np.linalg.norm(np.cross(force / np.linalg.norm(force), outward)) < ROUND_OFF  # 2.8e-16, 4.1e-16 measured
    assert force @ outward > 0


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["from above", "from below"])
def test_a_thin_two_sided_plate_stops_fast_spheres_from_either_side(side):
    """Spheres at 20 m/s (the issue's extreme impact) hit a plate of zero thickness from above
    or below: none passes through."""
    plate = {"name": "plate", "material": "grain", "builder": "plate",
             "builder_params": {"corners": [[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.05, 0.05, 0], [-0.05, 0.05, 0]]}}
    positions = [[x, y, side * (RADIUS + 0.001)] for x in (-0.02, 0.0, 0.02) for y in (-0.02, 0.02)]
    sim = scene([plate], positions, velocities=[[0.0, 0.0, -side * IMPACT_SPEED]] * len(positions), gravity=(0, 0, 0),
                restitution=0.5, rayleigh_fraction=0.2)
    sim.advance(int(0.002 / sim.time_step))
    position, velocity = first(sim, "position"), first(sim, "velocity")
    assert np.all(side * position[:, 2] > 0.0)  # all on their own side
    assert np.all(side * velocity[:, 2] > 0.4 * IMPACT_SPEED)  # bounced back at e ≈ 0.5
    assert sim.max_overlap_ratio() < 0.05


def test_a_pour_into_a_mesh_box_stays_inside_it():
    """216 spheres fall 4 cm into an open-top mesh box (soft spheres for a quick run): none
    ends below the floor or outside the walls."""
    low, high = -0.03, 0.03
    # six touching spheres fill the box's width; every other row 1 mm higher
    positions = [[-0.025 + 0.01 * i, -0.025 + 0.01 * j, 0.03 + 0.011 * k + 0.001 * (j % 2)]
                 for i in range(6) for j in range(6) for k in range(6)]
    soft = dict(MATERIAL, youngs_modulus=5e7)
    sim = scene([{"name": "box", "material": "grain", "builder": "box",
                  "builder_params": {"x_min": low, "x_max": high, "y_min": low, "y_max": high,
                                     "wall_heights": 0.2}}],
                positions, material=soft, restitution=0.3, domain=0.3)
    sim.advance(int(0.4 / sim.time_step))
    position = first(sim, "position")
    assert sim.n_particles == 216 and not sim.removed
    assert position[:, 2].min() > 0.0
    assert np.all(np.abs(position[:, :2]) < high)
    assert np.abs(first(sim, "velocity")).max() < 0.5  # it has come down and is settling


def test_bad_meshes_are_refused_naming_the_wall(tmp_path):
    (tmp_path / "broken.stl").write_text("solid nothing\nendsolid nothing\n")
    with pytest.raises(CaseError, match="mesh"):
        scene([{"name": "w", "material": "grain", "mesh": "broken.stl"}], [[0, 0, 0.05]],
              source=str(tmp_path / "case.toml"))
    # a corrupt file (random bytes): its name and a reason a user can act on, not a reader's insides
    (tmp_path / "corrupt.stl").write_bytes(np.random.default_rng(1).bytes(300))
    with pytest.raises(CaseError, match=r"corrupt\.stl") as refused:
        scene([{"name": "w", "material": "grain", "mesh": "corrupt.stl"}], [[0, 0, 0.05]],
              source=str(tmp_path / "case.toml"))
    assert "ModuleNotFoundError" not in str(refused.value) and "\n" not in str(refused.value)
    with pytest.raises(CaseError, match="does not exist"):
        scene([{"name": "w", "material": "grain", "mesh": "missing.stl"}], [[0, 0, 0.05]],
              source=str(tmp_path / "case.toml"))
    vertices = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], float)
    trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 1, 3]]), process=False).export(tmp_path / "flat.obj")
    with pytest.raises(CaseError, match="degenerate"):
        scene([{"name": "w", "material": "grain", "mesh": "flat.obj"}], [[0, 0, 0.05]],
              source=str(tmp_path / "case.toml"))
    with pytest.raises(CaseError, match="unknown geometry builder"):
        scene([{"name": "w", "material": "grain", "builder": "model_Z"}], [[0, 0, 0.05]])


@pytest.mark.parametrize("file_format", ["ply", "stl", "obj"])
def test_a_mesh_file_is_scaled_rotated_and_translated_as_the_case_says(tmp_path, file_format):
    """The wall's triangles are the file's, scaled, then turned about x, y, z (degrees), then
    moved (m): here a unit square, twice as large, turned 90° about z ((x, y) → (−y, x)) and
    moved by (1, 2, 3) m. Every format trimesh reads (PLY, STL, OBJ) gives the same triangles."""
    square = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    trimesh.Trimesh(square, np.array([[0, 1, 2], [0, 2, 3]]), process=False).export(tmp_path / f"square.{file_format}")
    raw = {
        "simulation": {"duration": 1.0, "domain_min": [-5.0] * 3, "domain_max": [5.0] * 3},
        "material": [MATERIAL],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.5}],
        "particle_type": [{"name": "a", "diameter": DIAMETER, "material": "grain"}],
        "wall": [{"name": "square", "material": "grain", "mesh": f"square.{file_format}", "scale": 2.0,
                  "rotate": [0.0, 0.0, 90.0], "translate": [1.0, 2.0, 3.0]}],
        "particles": [{"particle_type": "a", "positions": [[0.0, 0.0, 4.0]]}],
    }
    mesh = parse_case(raw, source=str(tmp_path / "case.toml")).mesh_walls[0]
    expected = np.stack([-2.0 * square[:, 1] + 1.0, 2.0 * square[:, 0] + 2.0, 2.0 * square[:, 2] + 3.0], axis=1)
    found = mesh.vertices[mesh.faces].reshape(-1, 3)
    # each corner of each triangle is one of the expected corners (welding may renumber them)
    distance = np.linalg.norm(found[:, None, :] - expected[None, :, :], axis=2).min(axis=1)
    assert np.all(distance < 1e-15 * 4.0)  # cos 90° = 6e-17 in doubles: round-off of the 4 m coordinates
    assert len(mesh.faces) == 2
    assert np.allclose(np.abs(mesh.normals[:, 2]), 1.0, rtol=0.0, atol=1e-15)  # still in a plane z = const
