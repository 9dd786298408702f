"""A sphere's contacts with a mesh are the local minima of the distance from its centre to the
surface (tdem.case.wall_mesh): one contact over a convex seam, edge or vertex, moving continuously from a
face to the edge to the next face with its tangential spring; one per face in an inner corner.

The seam test of the issue: a sphere (d = 20 mm, E = 700 MPa on a 7 GPa wall, e = 1, μ = 0, no
gravity) falling at 1 m/s along a face normal onto a convex ridge, 0.5 mm beside it, must leave
along that face's normal at 1 m/s, on either side of the ridge (the owner of the shared edge is
the lower-numbered triangle, so the two sides used to differ: 2.45° off on the other side, as
LIGGGHTS 3.8 is on the owner's side: bench/seam_liggghts.py)."""

import numpy as np
import pytest
import trimesh

from tdem.case import parse_case
from tdem.case.wall_mesh import mesh_contacts
from tdem.run.simulation import Simulation
from scenes import RIDGE_ANGLES, exit_errors, ridge_bounce_case, ridge_mesh
from tolerances import ROUND_OFF

RADIUS = 0.01  # m
GRAVITY = 9.81  # m/s²
DENSITY = 2500.0  # kg/m³
MASS = 4.0 / 3.0 * np.pi * RADIUS ** 3 * DENSITY  # kg
GRAIN = {"name": "grain", "youngs_modulus": 7e8, "poisson_ratio": 0.3, "density": DENSITY}
WALL = {"name": "wall", "youngs_modulus": 7e9, "poisson_ratio": 0.3, "density": DENSITY}
# Exit direction and speed after an elastic frictionless bounce (the tolerances).
# the nine elastic bounces leave 0 to 8.5e-7° off the expected direction and 1.84e-6 slow (the
# integrator's energy error over the contact; the same on a plane) (measured)
EXIT_ANGLE_TOLERANCE_DEG = 1e-5
EXIT_SPEED_TOLERANCE = 2e-5
# the overlap R − |p − c| of a 10 mm sphere pressed 8.5e-7 m: the subtraction keeps ~1e-12 of it
# (the ulp of 5e-3 m over 8.5e-7 m); 3.0e-12 measured
OVERLAP_ROUND_OFF = 3e-11


def write_mesh(tmp_path, name, vertices, faces):
    path = tmp_path / f"{name}.obj"
    trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False).export(path, digits=17)
    return {"name": name, "material": "wall", "mesh": str(path)}


def simulation(walls, positions, velocities=None, spins=None, gravity=(0.0, 0.0, -GRAVITY), restitution=0.5,
               friction=0.5, rayleigh_fraction=0.1, low=(-0.3, -0.3, -0.3), high=(1.5, 0.3, 0.3)):
    raw = {
        "simulation": {"duration": 1.0, "gravity": list(gravity), "rayleigh_fraction": rayleigh_fraction,
                       "domain_min": list(low), "domain_max": list(high)},
        "material": [GRAIN, WALL],
        "interaction": [{"materials": ["grain", "grain"], "restitution": restitution, "friction": friction},
                        {"materials": ["grain", "wall"], "restitution": restitution, "friction": friction}],
        "particle_type": [{"name": "ball", "diameter": 2 * RADIUS, "material": "grain"}],
        "wall": walls,
        "particles": [{"particle_type": "ball", "positions": [list(map(float, p)) for p in positions],
                       "velocities": [list(map(float, v)) for v in (velocities or [[0, 0, 0]] * len(positions))],
                       "angular_velocities": [list(map(float, w)) for w in (spins or [[0, 0, 0]] * len(positions))]}],
    }
    return Simulation(parse_case(raw, source="<mesh contact rule>"))


def by_id(sim, name):
    data = sim.particles([name, "particle_id"])
    return data[name][np.argsort(data["particle_id"])]


def contacts_held(sim):
    """Per particle (by id): its contacts' triangles, points and spring lengths."""
    order = np.argsort(sim.particles(["particle_id"])["particle_id"])
    count = sim.n_particles
    triangle = sim.state.mesh_triangle.to_numpy()[:count][order]
    point = sim.state.mesh_point.to_numpy()[:count][order]
    spring = np.linalg.norm(sim.state.mesh_history.to_numpy()[:count][order][..., :3], axis=-1)
    return triangle, point, spring


def test_a_sphere_bouncing_beside_or_on_a_convex_ridge_leaves_along_the_closest_features_normal(tmp_path):
    """Nine bounces in one scene (tests/scenes.py: ridge_bounce_case): at 7.5°, 30° and 90°,
    0.5 mm beside the ridge on either face (exit along that face's normal), and on the ridge
    itself from a direction inside the ridge's own region (exit along that direction)."""
    case, expected = ridge_bounce_case(tmp_path)
    sim = Simulation(case)
    sim.advance(int(round(case.simulation["duration"] / sim.time_step)))
    assert np.all(contacts_held(sim)[0] < 0)  # every bounce is over
    for angle, place, speed_error, off_deg in exit_errors(by_id(sim, "velocity"), expected):
        print(f"{angle:5.1f}° {place}: |v| − 1 = {speed_error:+.2e} m/s, {off_deg:.1e}° off")
        assert off_deg < EXIT_ANGLE_TOLERANCE_DEG, (angle, place, off_deg)
        assert abs(speed_error) < EXIT_SPEED_TOLERANCE, (angle, place, speed_error)


def two_slopes(first_slope_deg, second_slope_deg, origin, length=0.08, width=0.04):
    """A ramp falling in +x at ``first_slope_deg`` down to a seam along y through ``origin``,
    then at ``second_slope_deg``: a convex seam when the second is steeper, concave when not."""
    o, y = np.asarray(origin, float), np.array([0, width / 2, 0])
    a1, a2 = np.radians(first_slope_deg), np.radians(second_slope_deg)
    top = o + length * np.array([-np.cos(a1), 0, np.sin(a1)])
    bottom = o + length * np.array([np.cos(a2), 0, -np.sin(a2)])
    vertices = [top - y, top + y, o - y, o + y, bottom - y, bottom + y]
    faces = [[0, 2, 3], [0, 3, 1], [2, 4, 5], [2, 5, 3]]
    normals = [np.array([np.sin(a), 0, np.cos(a)]) for a in (a1, a2)]
    return vertices, faces, normals


def on_slope(origin, slope_deg, distance):
    """A resting sphere's centre on the first slope of :func:`two_slopes`, ``distance`` up from the seam."""
    a = np.radians(slope_deg)
    return (np.asarray(origin, float) + distance * np.array([-np.cos(a), 0, np.sin(a)])
            + RADIUS * np.array([np.sin(a), 0, np.cos(a)]))


def test_rolling_over_a_convex_seam_keeps_one_contact_its_force_and_its_spring(tmp_path):
    """Spheres roll without slip (μ = 0.5) down a 20° slope over a convex seam onto a 27.5° and a
    50° slope. The friction that makes them roll is a stretched tangential spring: it must pass
    from face to edge to face (triangle changes) with no reset, and the contact force must not
    jump at a triangle change by more than it changes on any other step of the roll."""
    walls, positions = [], []
    for index, second in enumerate((27.5, 50.0)):
        origin = (0.3 * index, 0.0, 0.0)
        vertices, faces, _ = two_slopes(20.0, second, origin)
        walls.append(write_mesh(tmp_path, f"convex{index}", vertices, faces))
        positions.append(on_slope(origin, 20.0, 0.002))
    sim = simulation(walls, positions)
    sim.advance(int(0.01 / sim.time_step))  # the landing sag settles; still on the first slope
    history = []
    for _ in range(int(0.08 / sim.time_step)):
        sim.advance(1)
        triangle, _, spring = contacts_held(sim)
        history.append((by_id(sim, "force"), by_id(sim, "position"), triangle, spring))
    for index in range(2):
        force = np.array([h[0][index] for h in history])
        triangles = [tuple(h[2][index][h[2][index] >= 0] - 4 * index) for h in history]  # 4 a mesh
        spring = np.array([h[3][index][h[2][index] >= 0].sum() for h in history])
        assert all(len(t) == 1 for t in triangles)  # exactly one contact all the way
        changes = np.array([a != b for a, b in zip(triangles, triangles[1:])])
        assert changes.sum() >= 1  # face A → (the seam's owner) → face B
        assert triangles[0][0] in (0, 1) and triangles[-1][0] in (2, 3)  # from face A onto face B
        force_step = np.linalg.norm(np.diff(force, axis=0), axis=1)
        spring_step = np.abs(np.diff(spring))
        print(f"convex seam {index}: {changes.sum()} triangle changes; largest force step "
              f"{force_step[changes].max() / (MASS * GRAVITY):.2e} W at a change, "
              f"{force_step[~changes].max() / (MASS * GRAVITY):.2e} W elsewhere; spring step "
              f"{spring_step[changes].max() / spring.max():.2e} of its largest at a change, "
              f"{spring_step[~changes].max() / spring.max():.2e} elsewhere")
        assert spring.min() > 0.0  # never reset
        assert force_step[changes].max() <= force_step[~changes].max()
        assert spring_step[changes].max() <= spring_step[~changes].max()


def plane_walls_of(vertices, faces, within_deg=180.0, inside=None):
    """One infinite plane per distinct face plane of a mesh, its normal towards ``inside`` (a
    point the surface encloses) or, without one, as the face's winding gives it, for the faces
    whose normal is then within ``within_deg`` of vertical (those a sphere can reach)."""
    walls, seen = [], []
    for face in faces:
        a, b, c = (np.asarray(vertices[k], float) for k in face)
        normal = np.cross(b - a, c - a)
        normal /= np.linalg.norm(normal)
        if inside is not None and normal @ (np.asarray(inside, float) - a) < 0.0:
            normal = -normal
        if normal[2] < np.cos(np.radians(within_deg)):
            continue
        if not any(abs(normal @ n - 1) < 1e-12 and abs((a - p) @ n) < 1e-12 for n, p in seen):
            seen.append((normal, a))
            walls.append({"name": f"plane{len(walls)}", "material": "wall",
                          "plane": {"point": a.tolist(), "normal": normal.tolist()}})
    return walls


def faceted_trough(facets, radius=0.05, width=0.04):
    """The inside of a horizontal faceted cylinder (axis y through the origin), a flat facet at
    the bottom, normals inward."""
    angle = 2 * np.pi * (np.arange(facets) + 0.5) / facets
    ring = np.stack([radius * np.sin(angle), np.zeros(facets), -radius * np.cos(angle)], axis=1)
    y = np.array([0, width / 2, 0])
    vertices = np.concatenate([ring - y, ring + y])
    faces = []
    for i in range(facets):
        j = (i + 1) % facets
        faces += [[i, facets + j, j], [i, facets + i, facets + j]]
    return vertices, faces


@pytest.mark.parametrize("surface", ["concave seam 7.5°", "24-facet cylinder", "96-facet cylinder"])
def test_rolling_across_concave_seams_is_rolling_on_their_planes(tmp_path, surface):
    """From the inside, a concave surface is the intersection of its faces' half-spaces: a sphere
    rolling (μ = 0.5) down into a concave seam, or back and forth in a faceted trough (24 and 96
    facets, released 25° up the side), must move exactly as against the infinite planes of its
    faces — the contact on each face with its own spring, carried over the faces' diagonal seams."""
    if surface.startswith("concave"):
        vertices, faces, _ = two_slopes(20.0, 12.5, (0.0, 0.0, 0.0))
        start = on_slope((0.0, 0.0, 0.0), 20.0, 0.006)
        duration = 0.15
    else:
        facets = int(surface.split("-")[0])
        vertices, faces = faceted_trough(facets)
        apothem = 0.05 * np.cos(np.pi / facets)
        tilt = np.radians(25.0)
        start = (apothem - RADIUS) * np.array([np.sin(tilt), 0, -np.cos(tilt)])
        duration = 0.3
    on_mesh = simulation([write_mesh(tmp_path, "surface", vertices, faces)], [start])
    # it swings ±25°; the trough's planes face its axis
    on_planes = simulation(plane_walls_of(vertices, faces, within_deg=45.0,
                                          inside=None if surface.startswith("concave") else (0.0, 0.0, 0.0)),
                           [start])
    steps = int(duration / on_mesh.time_step)
    largest_gap = largest_velocity_gap = 0.0
    for _ in range(50):
        on_mesh.advance(steps // 50)
        on_planes.advance(steps // 50)
        assert on_mesh.n_particles == on_planes.n_particles == 1  # nothing thrown out: a real comparison
        largest_gap = max(largest_gap, np.linalg.norm(by_id(on_mesh, "position") - by_id(on_planes, "position")))
        velocity_gap = np.linalg.norm(by_id(on_mesh, "velocity") - by_id(on_planes, "velocity"))
        largest_velocity_gap = max(largest_velocity_gap, velocity_gap)
        assert velocity_gap < 5e-12, velocity_gap  # 9.3e-15 to 5.4e-13 m/s measured
    travelled = np.linalg.norm(by_id(on_mesh, "position")[0] - start)
    print(f"{surface}: travelled {travelled * 1e3:.1f} mm, largest gap to the planes' run {largest_gap:.1e} m, {largest_velocity_gap:.1e} m/s")
    assert travelled > 0.01
    assert largest_gap < 1e-14  # 6.8e-17 to 9.3e-16 m measured: round-off


def faceted_dome(radius=0.03, subdivisions=2):
    """The upper half of an icosphere (convex facets, edges and vertices)."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    keep = np.all(sphere.vertices[sphere.faces][:, :, 2] >= -1e-12, axis=1)
    return sphere.vertices, sphere.faces[keep]


def test_an_elastic_sphere_bouncing_on_a_faceted_dome_keeps_its_energy(tmp_path):
    """Elastic (e = 1, μ = 0) spheres dropped onto faceted domes — on a face, near an edge, on a
    vertex and off the apex — bounce on faces, edges and vertices until they roll off: with one
    contact at the closest point the force is the gradient of one elastic energy, so kinetic plus
    potential energy is kept to 10⁻⁶ (round-off and the integrator's own error)."""
    vertices, faces = faceted_dome()
    top = vertices[:, 2].max()
    walls, positions = [], []
    offsets = ([0.0, 0.0], [0.0011, 0.0004], [0.0031, 0.0017], [0.0052, -0.0023], [-0.0041, 0.0061],
               [0.0075, 0.0012])
    for index, (dx, dy) in enumerate(offsets):
        shift = np.array([0.15 * index, 0.0, 0.0])
        walls.append(write_mesh(tmp_path, f"dome{index}", vertices + shift, faces))
        positions.append(shift + [dx, dy, top + RADIUS + 0.004])
    sim = simulation(walls, positions, restitution=1.0, friction=0.0, rayleigh_fraction=0.02,
                     low=(-0.3, -0.3, -2.0))

    def energy():
        velocity, height = by_id(sim, "velocity"), by_id(sim, "position")[:, 2]
        return 0.5 * MASS * np.sum(velocity ** 2, axis=1) + MASS * GRAVITY * height

    start = energy()
    impacts = np.zeros(len(offsets), dtype=int)
    touching = np.zeros(len(offsets), dtype=bool)
    for _ in range(int(0.25 / sim.time_step) // 20):
        sim.advance(20)
        now = np.any(contacts_held(sim)[0] >= 0, axis=1)
        impacts += now & ~touching
        touching = now
    change = np.abs(energy() - start) / start
    print(f"dome: impacts {impacts.tolist()}, relative energy change {change.max():.1e}")
    assert impacts.sum() >= 10
    assert change.max() < 1e-6


def test_a_sphere_resting_in_an_inner_corner_feels_both_faces(tmp_path):
    """A sphere settled in a 90° V (faces at ±45°): two contacts, each pressed by the statics'
    W / (2 cos 45°), i.e. each at the Hertz overlap of that load."""
    faces_at = np.radians(45.0)
    o, y = np.zeros(3), np.array([0, 0.02, 0])
    left = 0.05 * np.array([-np.cos(faces_at), 0, np.sin(faces_at)])
    right = 0.05 * np.array([np.cos(faces_at), 0, np.sin(faces_at)])
    vertices = [o - y, o + y, left - y, left + y, right - y, right + y]
    faces = [[0, 2, 3], [0, 3, 1], [0, 1, 5], [0, 5, 4]]
    start = [0.0, 0.0, RADIUS / np.cos(faces_at)]
    sim = simulation([write_mesh(tmp_path, "vee", vertices, faces)], [start], friction=0.0)
    sim.advance(int(0.05 / sim.time_step))
    triangle, point, _ = contacts_held(sim)
    assert np.count_nonzero(triangle[0] >= 0) == 2
    centre = by_id(sim, "position")[0]
    load = MASS * GRAVITY / (2 * np.cos(faces_at))
    youngs = 1.0 / ((1 - 0.3 ** 2) / GRAIN["youngs_modulus"] + (1 - 0.3 ** 2) / WALL["youngs_modulus"])
    hertz_overlap = (load / (4.0 / 3.0 * youngs * np.sqrt(RADIUS))) ** (2.0 / 3.0)
    overlaps = RADIUS - np.linalg.norm(point[0][triangle[0] >= 0] - centre, axis=1)
    assert np.allclose(overlaps, hertz_overlap, rtol=OVERLAP_ROUND_OFF, atol=0), (overlaps, hertz_overlap)
    found = mesh_contacts(centre[None], RADIUS, np.asarray(vertices), np.asarray(faces))
    assert len(found.particle) == 2  # the analysis counts the same two contacts


def test_the_numpy_rule_finds_one_contact_beside_a_convex_ridge_and_at_a_shared_vertex():
    """tdem.case.wall_mesh.mesh_contacts (insertion, analysis) applies the kernels' rule: one contact over
    a convex ridge on either side and on it, one at a vertex shared by 24 triangles."""
    for angle in RIDGE_ANGLES:
        vertices, faces, (down_a, normal_a), (down_b, normal_b) = ridge_mesh(angle, (0, 0, 0))
        centres = [0.0005 * down_a + 0.99 * RADIUS * normal_a, 0.0005 * down_b + 0.99 * RADIUS * normal_b,
                   [0, 0, 0.99 * RADIUS]]
        found = mesh_contacts(np.array(centres), RADIUS, np.asarray(vertices), np.asarray(faces))
        assert np.bincount(found.particle, minlength=3).tolist() == [1, 1, 1]
        assert np.allclose(found.distance, 0.99 * RADIUS, rtol=ROUND_OFF, atol=0)
    fan_angle = 2 * np.pi * np.arange(24) / 24
    fan = np.concatenate([[[0, 0, 0]], np.stack([np.cos(fan_angle), np.sin(fan_angle), np.zeros(24)], 1) * 0.05])
    fan_faces = [[0, 1 + k, 1 + (k + 1) % 24] for k in range(24)]
    found = mesh_contacts(np.array([[0, 0, 0.99 * RADIUS]]), RADIUS, fan, np.array(fan_faces))
    assert len(found.particle) == 1


def test_the_numpy_rule_finds_nothing_for_spheres_near_but_clear_of_a_mesh():
    """Candidate triangles within the search reach but no sphere touching: no contacts (the
    analysis of a bed that has left its walls)."""
    vertices, faces, _, _ = ridge_mesh(30.0, (0, 0, 0))
    found = mesh_contacts(np.array([[0.0, 0.0, 1.5 * RADIUS], [0.01, 0.0, 2.0 * RADIUS]]), RADIUS,
                          vertices, faces)
    assert len(found.particle) == 0 and found.point.shape == (0, 3)
