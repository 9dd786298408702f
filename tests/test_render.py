"""The headless renderer (tdem.render): cameras, occlusion, translucent walls, colours, frames,
videos and the VTK export. Small images, so the three kernels dominate the time (compiled once)."""
import base64
import math
from xml.etree import ElementTree

import numpy as np
import pytest
from tdem.render.camera import Camera
from tdem.render.colors import TYPE_PALETTE, coordination_numbers
from tdem.render.frames import FrameRenderer, render_snapshot
from tdem.render.overlay import nice_length
from tdem.render.raster import (
    EMPTY_KEY,
    Rasterizer,
    ShadingStyle,
    WallLayer,
)
from tdem.render.scene import DrawnMesh, ParticleFrame, TypeTable, plane_in_box
from tolerances import COORDINATE_ROUND_OFF_M, ROUND_OFF

#: Unlit shading: every covered pixel shows its base colour exactly (no light, AO or fog).
FLAT = ShadingStyle(ambient=1.0, diffuse=0.0, specular=0.0, fog_strength=0.0, ao_strength=0.0)
BACKGROUND = np.array(FLAT.background) * 255.0


def _quad(corners):
    """Two triangles (2, 3, 3) of a planar quadrilateral."""
    a, b, c, d = (np.asarray(p, float) for p in corners)
    return np.array([[a, b, c], [a, c, d]])


def _render(camera, centres, radii, colours, walls=None, style=FLAT, clip=None):
    rasterizer = Rasterizer(camera.width, camera.height)
    image = rasterizer.render(camera, np.asarray(centres, float), np.asarray(radii, float),
                              np.asarray(colours, np.float32), walls, style, clip).copy()
    return image, rasterizer.keys != EMPTY_KEY


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_sphere_appears_at_the_computed_pixel_with_the_computed_radius(projection):
    camera = Camera(eye=(0.02, -1.0, 0.05), target=(0.0, 0.0, 0.0), projection=projection,
                    vertical_fov_rad=math.radians(30.0), view_height_m=0.4, width=320, height=240)
    centre, radius = np.array([0.06, 0.1, -0.03]), 0.03      # off the axis: an ellipse in perspective
    _, covered = _render(camera, [centre], [radius], [[1.0, 0.0, 0.0]])
    rows, columns = np.nonzero(covered)
    expected_column, expected_row, expected_radius = camera.project_sphere(centre, radius)
    assert abs(columns.mean() + 0.5 - expected_column) < 0.3
    assert abs(rows.mean() + 0.5 - expected_row) < 0.3
    assert abs(math.sqrt(len(rows) / math.pi) - expected_radius) < 0.3
    assert expected_radius > 10.0                             # a meaningful size for the test


def test_camera_projection_matches_its_rays():
    camera = Camera(eye=(0.3, -0.8, 0.4), target=(0.0, 0.0, 0.1), width=200, height=100)
    point = np.array([0.05, 0.02, 0.12])
    column, row = camera.project(point)[0]
    origin, direction = camera.ray(column, row)
    offset = point - origin
    # the point lies on the ray through its own pixel
    assert np.linalg.norm(offset - offset.dot(direction) * direction) < 1e-12
    assert camera.project(camera.target)[0] == pytest.approx([100.0, 50.0], abs=1e-13)


def test_near_sphere_hides_far_sphere():
    camera = Camera(eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0), projection="orthographic",
                    view_height_m=0.4, width=160, height=160)
    near, far = [0.0, -0.1, 0.0], [0.0, 0.1, 0.0]
    red, green = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]
    for order in ((0, 1), (1, 0)):                            # independent of the input order
        centres = np.array([near, far])[list(order)]
        colours = np.array([red, green])[list(order)]
        radii = np.array([0.03, 0.06])[list(order)]
        image, _ = _render(camera, centres, radii, colours)
        assert np.allclose(image[80, 80], [255, 0, 0], rtol=0, atol=1)              # the near one in front
        column_outside_near = 80 + round(0.045 / camera.pixel_m)            # inside far only
        assert np.allclose(image[80, column_outside_near], [0, 255, 0], rtol=0, atol=1)


def test_wall_in_front_tints_and_does_not_erase_what_is_behind():
    camera = Camera(eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0), projection="orthographic",
                    view_height_m=0.4, width=160, height=160)
    sphere_rgb = [0.9, 0.2, 0.1]
    pane = _quad([(-0.1, -0.2, -0.1), (0.1, -0.2, -0.1), (0.1, -0.2, 0.1), (-0.1, -0.2, 0.1)])
    wall_rgba = [0.2, 0.4, 1.0, 0.3]
    walls = WallLayer(pane, np.tile(np.array(wall_rgba, np.float32), (2, 1)), np.zeros((0, 2, 3)))
    bare, _ = _render(camera, [[0.0, 0.0, 0.0]], [0.05], [sphere_rgb])
    tinted, _ = _render(camera, [[0.0, 0.0, 0.0]], [0.05], [sphere_rgb], walls)
    pane_only, _ = _render(camera, [[0.0, 0.0, 0.0]], [0.0], [sphere_rgb], walls)
    centre = (80, 80)
    sphere_pixel, tinted_pixel, pane_pixel = (img[centre].astype(float) for img in (bare, tinted, pane_only))
    assert np.abs(tinted_pixel - sphere_pixel).max() > 20          # the wall changes the colour ...
    assert np.abs(tinted_pixel - pane_pixel).max() > 40            # ... but the sphere still shows
    assert tinted_pixel[0] > tinted_pixel[2]                        # still reddish behind a blue pane
    # the same pane behind the sphere changes nothing
    pane_behind = pane + np.array([0.0, 0.4, 0.0])
    walls_behind = WallLayer(pane_behind, walls.colours, walls.edges)
    behind, _ = _render(camera, [[0.0, 0.0, 0.0]], [0.05], [sphere_rgb], walls_behind)
    assert np.array_equal(behind[centre], bare[centre])


def test_seam_between_two_triangles_is_invisible():
    # square pixels of 2.5 mm: the quad's diagonal x = z runs through pixel centres
    camera = Camera(eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0), projection="orthographic",
                    view_height_m=0.4, width=160, height=160)
    pane = _quad([(-0.15, 0.0, -0.15), (0.15, 0.0, -0.15), (0.15, 0.0, 0.15), (-0.15, 0.0, 0.15)])
    walls = WallLayer(pane, np.tile(np.array([0.2, 0.3, 0.9, 0.4], np.float32), (2, 1)), np.zeros((0, 2, 3)))
    image, _ = _render(camera, [[0.0, 0.5, 0.0]], [0.0], [[0.0, 0.0, 0.0]], walls)
    inside = image[30:130, 30:130].reshape(-1, 3)
    assert np.ptp(inside, axis=0).max() <= 1                        # one flat tint, diagonal included


def test_colour_by_type_is_the_type_colour_at_the_centre_pixel():
    frame = ParticleFrame(position=np.array([[-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]]), radius=np.array([0.04, 0.03]),
                          type=np.array([0, 1]), id=np.arange(2), velocity=np.zeros((2, 3)))
    types = TypeTable(("large", "small"), (0.08, 0.06))
    renderer = FrameRenderer([], view="side", size=(200, 120), types=types, particle_bounds=frame.bounds(),
                             overlays=False, style=FLAT)
    image = renderer.render(frame)
    for index in range(2):
        column, row = np.floor(renderer.camera.project(frame.position[index])[0]).astype(int)
        pixel = image[row, column]
        assert np.allclose(pixel, np.rint(TYPE_PALETTE[frame.type[index]] * 255.0), rtol=0, atol=1)


def _scene(n=200, seed=3):
    rng = np.random.default_rng(seed)
    position = rng.uniform([0.01, -0.09, 0.01], [0.29, 0.09, 0.15], (n, 3))
    data = {"position": position, "radius": np.where(np.arange(n) % 4 == 0, 0.01, 0.005),
            "type": (np.arange(n) % 4 != 0).astype(np.int32), "velocity": rng.normal(0, 0.3, (n, 3)),
            "time": 0.5}
    walls = {"container": (np.array([(0, -0.1, 0), (0.3, -0.1, 0), (0.3, 0.1, 0), (0, 0.1, 0),
                                     (0, -0.1, 0.3), (0.3, -0.1, 0.3), (0, 0.1, 0.3), (0.3, 0.1, 0.3)]),
                           np.array([[0, 1, 2], [0, 2, 3], [0, 1, 5], [0, 5, 4], [3, 2, 7], [3, 7, 6]])),
             "ramp_floor": (np.array([(-0.3, -0.07, 0.5), (0.0, -0.07, 0.33), (0.0, 0.07, 0.33), (-0.3, 0.07, 0.5)]),
                            np.array([[0, 1, 2], [0, 2, 3]]))}
    return data, walls


@pytest.mark.parametrize("view", ["iso", "side", "container", "top", "ramp", "section"])
def test_frame_has_the_size_is_not_blank_and_repeats_exactly(view):
    data, walls = _scene()
    image = render_snapshot(data, walls, view=view, size=(240, 136), color_by="speed")
    assert image.shape == (136, 240, 3) and image.dtype == np.uint8
    assert image.astype(float).var(axis=(0, 1)).sum() > 100.0
    assert np.array_equal(image, render_snapshot(data, walls, view=view, size=(240, 136), color_by="speed"))


def test_each_view_looks_from_where_it_says():
    """From above ("top") a sphere over another hides it (the same pixel); from the side it is
    higher in the picture; "side" looks along y (a step in y moves nothing sideways); and the
    five views of one scene are five different pictures."""
    low, high, behind = (0.15, 0.0, 0.02), (0.15, 0.0, 0.14), (0.15, 0.05, 0.02)
    frame = ParticleFrame.from_data({"position": np.array([low, high, behind]), "radius": np.full(3, 0.01),
                                     "type": np.zeros(3, dtype=np.int32)})
    pixels = {name: FrameRenderer([], view=name, size=(200, 200), particle_bounds=frame.bounds(), overlays=False,
                                  style=FLAT).camera.project(frame.position)
              for name in ("top", "side")}
    assert np.allclose(pixels["top"][0], pixels["top"][1], rtol=0, atol=1e-13)  # straight above: one pixel
    assert pixels["side"][1][1] < pixels["side"][0][1] - 10.0  # higher up, smaller row number
    assert abs(pixels["side"][2][0] - pixels["side"][0][0]) < 1e-9  # along the line of sight
    data, walls = _scene()
    images = [render_snapshot(data, walls, view=name, size=(240, 136)) for name in ("iso", "side", "top", "ramp", "section")]
    assert all(not np.array_equal(images[i], images[j]) for i in range(5) for j in range(i + 1, 5))


def test_section_removes_the_near_half_and_shows_cut_faces():
    frame = ParticleFrame.from_data({"position": np.array([[0.10, -0.05, 0.05], [0.20, 0.05, 0.05], [0.15, 0.0, 0.12]]),
                                     "radius": np.array([0.02, 0.02, 0.02]), "type": np.array([0, 0, 1])})
    # no walls: the frame is the particles' bounds, the plane y = 0 their middle
    views = {name: FrameRenderer([], view=name, size=(200, 200),
                                 particle_bounds=frame.bounds(), overlays=False, style=FLAT)
             for name in ("container", "section")}
    images = {name: renderer.render(frame) for name, renderer in views.items()}
    camera = views["section"].camera
    near_pixel, far_pixel, cut_pixel = (tuple(np.floor(camera.project(p)[0][::-1]).astype(int)) for p in frame.position)
    blue = np.rint(TYPE_PALETTE[0] * 255.0)
    assert np.allclose(images["container"][near_pixel], blue, rtol=0, atol=1)   # seen from the side ...
    assert not np.allclose(images["section"][near_pixel], blue, rtol=0, atol=30)  # ... cut away in the section
    assert np.allclose(images["section"][far_pixel], blue, rtol=0, atol=1)      # behind the plane: kept
    # the sphere on the plane shows its cut face, shaded by the cap factor
    assert np.allclose(images["section"][cut_pixel], np.rint(TYPE_PALETTE[1] * FLAT.cap_shade * 255.0), rtol=0, atol=1)


def _write_run(run_dir, n_snapshots=3, n=40):
    from tdem.io.run_folder import RunWriter

    data, walls = _scene(n)
    writer = RunWriter(run_dir, "render_test", "[simulation]\n", ["large", "small"], [0.02, 0.01], [2500.0, 2500.0],
                       walls=walls)
    for index in range(n_snapshots):
        snapshot = {"id": np.arange(n, dtype=np.int64), "type": data["type"], "radius": data["radius"],
                    "position": data["position"] + [0.0, 0.0, 0.01 * index],
                    "velocity": data["velocity"] * (index + 1), "angular_velocity": np.ones((n, 3)) * index}
        writer.snapshot(0.1 * index, 100 * index, snapshot)
    writer.final(0.1 * (n_snapshots - 1), 100 * (n_snapshots - 1), snapshot, {"status": "settled"})
    writer.close()
    return data, walls


def _parser():
    from tdem.cli import build_parser

    return build_parser()


def test_render_video_has_one_frame_per_snapshot(tmp_path):
    import imageio.v2 as imageio

    run_dir = tmp_path / "run"
    _write_run(run_dir, n_snapshots=4)
    args = _parser().parse_args(["render", str(run_dir), "--view", "side", "--video", "--size", "99x65",
                                 "--color-by", "height", "--quiet"])
    assert args.handler(args) == 0
    pngs = sorted((run_dir / "frames" / "side").glob("*.png"))
    assert [p.stem for p in pngs] == ["000000", "000001", "000002", "000003"]
    assert imageio.imread(pngs[0]).shape == (65, 99, 3)
    with imageio.get_reader(run_dir / "frames" / "side.mp4", format="FFMPEG") as reader:
        frames = [frame for frame in reader]
    assert len(frames) == 4
    assert frames[0].shape[:2] == (66, 100)                      # padded to even for H.264


def test_render_all_views_coloured_by_type_into_another_folder(tmp_path):
    """`--view all` writes every view's frames (each a different picture), `--out` elsewhere."""
    import imageio.v2 as imageio

    from tdem.render.views import VIEW_NAMES

    run_dir, out = tmp_path / "run", tmp_path / "pictures"
    _write_run(run_dir, n_snapshots=1)
    args = _parser().parse_args(["render", str(run_dir), "--view", "all", "--size", "120x80", "--color-by", "type",
                                 "--out", str(out), "--quiet"])
    assert args.handler(args) == 0
    images = {view: imageio.imread(out / view / "000000.png") for view in VIEW_NAMES}
    assert all(image.shape == (80, 120, 3) for image in images.values())
    names = list(images)
    assert all(not np.array_equal(images[a], images[b]) for i, a in enumerate(names) for b in names[i + 1:])
    assert not (run_dir / "frames").exists()


def test_vtk_export_into_another_folder(tmp_path):
    run_dir, out = tmp_path / "run", tmp_path / "for_paraview"
    _write_run(run_dir, n_snapshots=2)
    args = _parser().parse_args(["export", "vtk", str(run_dir), "--out", str(out), "--quiet"])
    assert args.handler(args) == 0
    pvd = ElementTree.parse(out / "run.pvd").getroot()
    assert len([d for d in pvd.iter("DataSet") if d.get("file", "").startswith("particles_")]) == 2
    assert not (run_dir / "vtk").exists()


def _read_vtk_arrays(path):
    """{name: array} of every DataArray of a VTK XML file (binary, UInt64 header), parsed here
    independently of the writer."""
    root = ElementTree.parse(path).getroot()
    assert root.get("header_type") == "UInt64"
    kinds = {"Float64": np.float64, "Float32": np.float32, "Int64": np.int64, "Int32": np.int32, "UInt8": np.uint8}
    arrays = {}
    for element in root.iter("DataArray"):
        raw = base64.b64decode(element.text)
        n_bytes = int(np.frombuffer(raw[:8], dtype=np.uint64)[0])
        values = np.frombuffer(raw[8:8 + n_bytes], dtype=kinds[element.get("type")])
        components = int(element.get("NumberOfComponents", "1"))
        arrays[element.get("Name")] = values.reshape(-1, components) if components > 1 else values
    return root, arrays


def test_vtk_export_reads_back_with_the_same_values(tmp_path):
    from tdem.render.scene import RunScene

    run_dir = tmp_path / "run"
    _write_run(run_dir, n_snapshots=2)
    args = _parser().parse_args(["export", "vtk", str(run_dir), "--quiet"])
    assert args.handler(args) == 0
    run = RunScene.open(run_dir)
    for name in ("000000", "000001"):
        frame = run.read(name)
        root, arrays = _read_vtk_arrays(run_dir / "vtk" / f"particles_{name}.vtu")
        piece = root.find("UnstructuredGrid/Piece")
        assert int(piece.get("NumberOfPoints")) == frame.count
        assert np.array_equal(arrays["Points"], frame.position)
        assert np.array_equal(arrays["radius"], frame.radius)
        assert np.array_equal(arrays["type"], frame.type)
        assert np.array_equal(arrays["velocity"], frame.velocity)
        assert np.array_equal(arrays["cn"], coordination_numbers(frame.position, frame.radius))
        assert np.array_equal(arrays["types"], np.ones(frame.count))      # vertex cells
    pvd = ElementTree.parse(run_dir / "vtk" / "run.pvd").getroot()
    particle_sets = [d for d in pvd.iter("DataSet") if d.get("part") == "0"]
    assert [float(d.get("timestep")) for d in particle_sets] == [0.0, 0.1]
    _, wall = _read_vtk_arrays(run_dir / "vtk" / "wall_container.vtp")
    container = next(w for w in run.walls if w.name == "container")
    assert np.array_equal(wall["Points"], container.vertices)
    assert np.array_equal(wall["connectivity"].reshape(-1, 3), container.faces)
    assert (run_dir / "vtk" / "wall_ramp_floor.stl").stat().st_size > 0


def test_coordination_numbers_of_a_touching_row():
    position = np.array([[0.0, 0, 0], [0.02, 0, 0], [0.04, 0, 0], [0.1, 0, 0]])
    assert coordination_numbers(position, np.full(4, 0.01)).tolist() == [1, 2, 1, 0]


def test_plane_cut_of_a_box_and_feature_edges():
    square = plane_in_box((0, 0, 0.25), (0, 0, 1), (0, 0, 0), (1, 2, 1))
    triangles = square.triangles
    area = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1).sum()
    assert area == pytest.approx(2.0, rel=ROUND_OFF, abs=0)
    assert np.allclose(square.vertices[:, 2], 0.25, rtol=0, atol=COORDINATE_ROUND_OFF_M)
    assert plane_in_box((0, 0, 5), (0, 0, 1), (0, 0, 0), (1, 1, 1)) is None
    from tdem.geometry.primitives import closed_box

    box = closed_box((0, 0, 0), (1, 1, 1))
    assert len(DrawnMesh("box", box.vertices, box.faces).feature_edges()) == 12   # no face diagonals


def test_scale_bar_length_is_a_round_number():
    assert nice_length(0.37) == pytest.approx(0.2, rel=ROUND_OFF, abs=0)
    assert nice_length(0.051) == pytest.approx(0.05, rel=ROUND_OFF, abs=0)
    assert nice_length(1.0) == pytest.approx(1.0, rel=ROUND_OFF, abs=0)


def test_the_tdem_parser_has_render_and_export_vtk_and_loads_no_taichi():
    import subprocess
    import sys

    parser = _parser()
    assert parser.parse_args(["export", "vtk", "RUN"]).run_dir == "RUN"
    assert parser.parse_args(["render", "RUN", "--view", "side"]).view == "side"
    # building the parser must stay cheap: no Taichi (and its banner) for `tdem --version`
    code = "import sys; from tdem.cli import build_parser; build_parser(); print(any(name in sys.modules for name in ('taichi', 'quadrants', 'taichi_forge')))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "False"


def test_plane_walls_of_the_case_are_drawn_where_they_cut_the_domain(tmp_path):
    from tdem.io.run_folder import RunWriter
    from tdem.render.scene import RunScene

    case = ("[simulation]\ndomain_min = [-0.05, -0.05, -0.01]\ndomain_max = [0.05, 0.05, 0.2]\n"
            "[[wall]]\nname = \"floor\"\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] }\n"
            "[[wall]]\nname = \"x_max\"\nplane = { point = [0.04, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] }\n")
    RunWriter(tmp_path / "run", "planes", case, ["bead"], [0.01], [2500.0]).close()
    walls = {wall.name: wall for wall in RunScene.open(tmp_path / "run").walls}
    assert set(walls) == {"floor", "x_max"}
    assert np.allclose(walls["floor"].vertices[:, 2], 0.0, rtol=0, atol=COORDINATE_ROUND_OFF_M)
    assert np.allclose(np.ptp(walls["floor"].vertices, axis=0)[:2], [0.1, 0.1], rtol=0, atol=COORDINATE_ROUND_OFF_M)
    assert np.allclose(walls["x_max"].vertices[:, 0], 0.04, rtol=0, atol=COORDINATE_ROUND_OFF_M)
    assert np.allclose(np.ptp(walls["x_max"].vertices, axis=0)[1:], [0.1, 0.21], rtol=0, atol=COORDINATE_ROUND_OFF_M)


@pytest.mark.parametrize("model", ["A", "F"])
def test_each_view_of_a_thesis_scene_frames_what_its_name_says(model):
    """Model A's and F's walls (ramp, disruptors, container) through every view: the views of the
    whole scene (iso, side, top) hold every wall's outline inside the frame with a margin; the
    container view holds the container (and crops the ramp above it, as its name says)."""
    from tdem.case import case_path_for_model, load_case
    from tdem.render.views import FRAME_MARGIN, PART_VIEWS, VIEW_NAMES, view_setup

    case = load_case(case_path_for_model(model))
    walls = [DrawnMesh(mesh.name, mesh.vertices, mesh.faces) for mesh in case.mesh_walls]
    width, height = 320, 180
    margin_px = 0.5 * FRAME_MARGIN * height  # at least half the margin on the tighter side

    def inside(camera, points):
        pixels = camera.project(points)
        return (pixels[:, 0].min() >= margin_px and pixels[:, 0].max() <= width - margin_px
                and pixels[:, 1].min() >= margin_px and pixels[:, 1].max() <= height - margin_px)

    every_vertex = np.concatenate([wall.vertices for wall in walls])
    for name in set(VIEW_NAMES) - set(PART_VIEWS):
        assert inside(view_setup(name, walls, None, width, height).camera, every_vertex), name
    container = next(wall for wall in walls if "container" in wall.name)
    camera = view_setup("container", walls, None, width, height).camera
    assert inside(camera, container.vertices) and not inside(camera, every_vertex)


def test_colour_bar_ends_are_rounded_to_the_resolution_of_their_range():
    """Three digits of the range's span: a floor at −3.91e-05 m beside a top at 0.0834 m reads 0
    (a round-off of the settled bed, not a depth), the top 0.0834; speeds 0.0012–2.93 m/s read
    0 and 2.93; a tiny range keeps its digits in scientific notation."""
    from tdem.render.overlay import tick_label

    assert [tick_label(v, -3.91e-05, 0.0834) for v in (-3.91e-05, 0.0834)] == ["0", "0.0834"]
    assert [tick_label(v, 0.0012, 2.93) for v in (0.0012, 2.93)] == ["0", "2.93"]
    assert [tick_label(v, 0.0, 12.0) for v in (0.0, 12.0)] == ["0", "12"]
    assert [tick_label(v, 1.2e-7, 3.0e-7) for v in (1.2e-7, 3.0e-7)] == ["1.2e-07", "3e-07"]
