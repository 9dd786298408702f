"""The thesis scenes as models.md gives them: ramp, disruptors, container, Models A–F, Zhang."""

import math

import numpy as np
import pytest

from tdem.geometry import (
    DISRUPTOR_HEIGHT_M,
    MODEL_NAMES,
    THESIS_COMPLEXITY_MM,
    THESIS_RAMP,
    container_mesh,
    disruptor_complexity_mm,
    edge_element,
    export_model_stls,
    insertion_boxes,
    mesh_problems,
    model_disruptor_mesh,
    model_meshes,
    read_stl,
    semicircle_element,
    slanted_element,
    zhang2001_insertion_region,
    zhang2001_meshes,
)
from tolerances import COORDINATE_ROUND_OFF_M, ROUND_OFF

MM = 1e-3  # metres per millimetre: spec numbers are read in mm, code works in m
COORD_TOL = 0.01 * MM  # models.md prints coordinates to 0.01 mm
ANGLE_ROUND_OFF_DEG = 1e-13  # an angle of tens of degrees from rounded coordinates: 2e-14 measured


@pytest.fixture(scope="module")
def all_models():
    return {model: model_meshes(model) for model in MODEL_NAMES}


# --- disruptor complexity -------------------------------------------------------------------

@pytest.mark.parametrize(
    "model, complexity_mm", [("A", 0.0), ("B", 50.0), ("C", 47.1), ("D", 97.1), ("E", 97.1), ("F", 147.1)]
)
def test_disruptor_complexity_matches_the_thesis_table(model, complexity_mm):
    assert THESIS_COMPLEXITY_MM[model] == complexity_mm
    assert disruptor_complexity_mm(model) == pytest.approx(complexity_mm, abs=0.05)


def test_complexity_from_the_mesh_equals_the_elements_polyline_lengths():
    slanted, semicircle, edge = slanted_element(), semicircle_element(), edge_element()
    assert slanted.floor_length == pytest.approx(50 * MM, abs=COORDINATE_ROUND_OFF_M)
    assert edge.floor_length == pytest.approx(50 * MM, abs=COORDINATE_ROUND_OFF_M)
    # 24 chords of a 15 mm half circle: 2·r·24·sin(π/48), within 0.04 mm of π·15 mm
    assert semicircle.floor_length == pytest.approx(2 * 15 * MM * 24 * math.sin(math.pi / 48), rel=ROUND_OFF, abs=0)
    total = slanted.floor_length + semicircle.floor_length + edge.floor_length
    assert disruptor_complexity_mm("F") == pytest.approx(total / MM, rel=ROUND_OFF, abs=0)


def test_finer_semicircle_approaches_pi_times_15_mm():
    assert disruptor_complexity_mm("C", semicircle_segments=96) == pytest.approx(math.pi * 15, abs=0.005)


# --- ramp -----------------------------------------------------------------------------------

def test_ramp_exit_edge_is_at_x_30_mm_z_340_mm():
    for point in THESIS_RAMP.exit_edge:
        assert point[0] == pytest.approx(30 * MM, abs=COORDINATE_ROUND_OFF_M)
        assert point[2] == pytest.approx(340 * MM, abs=COORDINATE_ROUND_OFF_M)
    assert sorted(THESIS_RAMP.exit_edge[:, 1]) == pytest.approx([-75 * MM, 75 * MM], abs=COORDINATE_ROUND_OFF_M)


def test_ramp_upper_edge_is_at_x_minus_316_41_mm_z_540_mm():
    for point in THESIS_RAMP.upper_edge:
        assert point[0] == pytest.approx(-316.41 * MM, abs=COORD_TOL)
        assert point[2] == pytest.approx(540 * MM, abs=COORDINATE_ROUND_OFF_M)


def test_ramp_floor_slopes_30_degrees_down_toward_plus_x():
    mesh = model_meshes("A")["ramp_floor"]
    normal = mesh.face_normals[0]
    assert np.allclose(mesh.face_normals, normal, rtol=0, atol=ROUND_OFF)
    assert math.degrees(math.acos(normal[2])) == pytest.approx(30.0, abs=ANGLE_ROUND_OFF_DEG)
    assert normal[0] > 0  # normal tilts downstream: the floor descends toward +x
    drop = THESIS_RAMP.floor_point(400 * MM, 0.0) - THESIS_RAMP.floor_point(0.0, 0.0)
    assert math.degrees(math.atan2(-drop[2], drop[0])) == pytest.approx(30.0, abs=ANGLE_ROUND_OFF_DEG)


def test_ramp_floor_is_400_by_150_mm():
    mesh = model_meshes("A")["ramp_floor"]
    assert mesh.area == pytest.approx(0.400 * 0.150, rel=ROUND_OFF, abs=0)
    assert mesh.bounds[:, 1] == pytest.approx([-75 * MM, 75 * MM], abs=COORDINATE_ROUND_OFF_M)


def test_ramp_side_walls_reach_150_mm_vertically_above_the_floor():
    mesh = model_meshes("A")["ramp_side_walls"]
    v = mesh.vertices
    assert set(np.round(np.abs(v[:, 1]) / MM, 9)) == {75.0}
    height_above_floor = v[:, 2] - THESIS_RAMP.floor_height_at_x(v[:, 0])
    assert sorted(set(np.round(height_above_floor / MM, 9))) == [0.0, 150.0]
    # normals face the chute: +y on the y = −75 mm wall, −y on the y = +75 mm wall
    centres = mesh.triangles_center
    assert np.all(np.sign(mesh.face_normals[:, 1]) == -np.sign(centres[:, 1]))


def test_ramp_back_wall_is_x_top_from_540_to_690_mm():
    mesh = model_meshes("A")["ramp_back_wall"]
    assert np.allclose(mesh.vertices[:, 0], THESIS_RAMP.x_top, rtol=0, atol=COORDINATE_ROUND_OFF_M)
    assert mesh.bounds[:, 1] == pytest.approx([-75 * MM, 75 * MM], abs=COORDINATE_ROUND_OFF_M)
    assert mesh.bounds[:, 2] == pytest.approx([540 * MM, 690 * MM], abs=COORDINATE_ROUND_OFF_M)
    assert np.all(mesh.face_normals[:, 0] > 0.999)  # faces downstream, onto the chute


def test_ramp_exit_edge_lies_inside_the_container_footprint():
    box = container_mesh().bounds
    for t in np.linspace(0.0, 1.0, 11):
        a, b = THESIS_RAMP.exit_edge
        x, y, _ = a + t * (b - a)
        assert box[0, 0] < x < box[1, 0]
        assert box[0, 1] < y < box[1, 1]


def test_ramp_exit_is_40_mm_above_the_upstream_wall_rim_and_passes_it_at_357_mm():
    upstream_rim_z = 300 * MM
    assert THESIS_RAMP.exit_edge[0, 2] - upstream_rim_z == pytest.approx(40 * MM, abs=COORDINATE_ROUND_OFF_M)
    assert THESIS_RAMP.floor_height_at_x(0.0) == pytest.approx(357 * MM, abs=0.5 * MM)


# --- disruptors -----------------------------------------------------------------------------

def test_slanted_pair_runs_from_140_75_to_157_68_57_32_in_floor_coordinates():
    for polyline, side in zip(slanted_element().polylines, (1, -1)):
        assert polyline[0] == pytest.approx([140 * MM, side * 75 * MM], abs=COORDINATE_ROUND_OFF_M)
        assert polyline[-1] == pytest.approx([157.68 * MM, side * 57.32 * MM], abs=COORD_TOL)


def test_slanted_plates_stand_on_the_floor_at_f_of_their_endpoints():
    mesh = model_disruptor_mesh("B")
    for s_mm, y_mm in [(140, 75), (157.68, 57.32), (140, -75), (157.68, -57.32)]:
        foot = THESIS_RAMP.floor_point(s_mm * MM, y_mm * MM)
        distance = np.linalg.norm(mesh.vertices - foot, axis=1).min()
        assert distance < COORD_TOL
        top = foot + (0, 0, 60 * MM)
        assert np.linalg.norm(mesh.vertices - top, axis=1).min() < COORD_TOL


def test_edge_pair_runs_from_350_75_to_367_68_57_32():
    for polyline, side in zip(edge_element().polylines, (1, -1)):
        assert polyline[0] == pytest.approx([350 * MM, side * 75 * MM], abs=COORDINATE_ROUND_OFF_M)
        assert polyline[-1] == pytest.approx([367.68 * MM, side * 57.32 * MM], abs=COORD_TOL)


def test_semicircle_has_apex_240_0_and_ends_255_plus_minus_15():
    (points,) = semicircle_element().polylines
    assert len(points) - 1 >= 24
    assert points[0] == pytest.approx([255 * MM, -15 * MM], abs=COORDINATE_ROUND_OFF_M)
    assert points[-1] == pytest.approx([255 * MM, 15 * MM], abs=COORDINATE_ROUND_OFF_M)
    apex = points[np.argmin(points[:, 0])]
    assert apex == pytest.approx([240 * MM, 0.0], abs=COORDINATE_ROUND_OFF_M)  # faces upstream
    radius = np.linalg.norm(points - [255 * MM, 0.0], axis=1)
    assert radius == pytest.approx(np.full(len(points), 15 * MM), abs=COORDINATE_ROUND_OFF_M)


def test_semicircle_refuses_fewer_than_24_segments():
    with pytest.raises(ValueError, match="24"):
        semicircle_element(segments=12)


@pytest.mark.parametrize("model", ["B", "C", "D", "E", "F"])
def test_disruptor_tops_are_60_mm_vertically_above_the_floor(model):
    v = model_disruptor_mesh(model).vertices
    height_above_floor = v[:, 2] - THESIS_RAMP.floor_height_at_x(v[:, 0])
    assert height_above_floor.min() == pytest.approx(0.0, abs=COORDINATE_ROUND_OFF_M)
    assert height_above_floor.max() == pytest.approx(60 * MM, abs=COORDINATE_ROUND_OFF_M)
    assert DISRUPTOR_HEIGHT_M == 60 * MM


@pytest.mark.parametrize("model", ["B", "C", "D", "E", "F"])
def test_disruptors_stand_within_the_ramp(model):
    v = model_disruptor_mesh(model).vertices
    s = THESIS_RAMP.s_at_x(v[:, 0])
    assert s.min() >= 0.0 and s.max() <= 400 * MM
    assert np.abs(v[:, 1]).max() <= 75 * MM + 1e-12


def test_plates_are_vertical():
    normals = model_disruptor_mesh("F").face_normals
    assert np.abs(normals[:, 2]).max() < 1e-9


# --- container and insertion ----------------------------------------------------------------

def test_container_is_300_by_200_mm_with_upstream_wall_300_others_400_mm():
    mesh = container_mesh()
    assert mesh.bounds[:, 0] == pytest.approx([0.0, 300 * MM], abs=COORDINATE_ROUND_OFF_M)
    assert mesh.bounds[:, 1] == pytest.approx([-100 * MM, 100 * MM], abs=COORDINATE_ROUND_OFF_M)
    assert mesh.bounds[:, 2] == pytest.approx([0.0, 400 * MM], abs=COORDINATE_ROUND_OFF_M)
    v = mesh.vertices
    assert v[np.isclose(v[:, 0], 0.0, rtol=0, atol=COORDINATE_ROUND_OFF_M), 2].max() == pytest.approx(400 * MM, abs=COORDINATE_ROUND_OFF_M)  # side walls' corner
    upstream = mesh.triangles_center[:, 0] < 1e-12
    assert mesh.triangles[upstream][:, :, 2].max() == pytest.approx(300 * MM, abs=COORDINATE_ROUND_OFF_M)
    far_wall = mesh.triangles_center[:, 0] > 300 * MM - 1e-12
    side_walls = np.abs(mesh.triangles_center[:, 1]) > 100 * MM - 1e-12
    for wall_faces in (far_wall, side_walls):
        assert mesh.triangles[wall_faces][:, :, 2].max() == pytest.approx(400 * MM, abs=COORDINATE_ROUND_OFF_M)


def test_container_normals_face_inside_and_its_top_is_open():
    mesh = container_mesh()
    inside = np.array([150 * MM, 0.0, 150 * MM])
    to_inside = inside - mesh.triangles_center
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals, to_inside) > 0)
    assert not mesh.is_watertight
    assert mesh.area == pytest.approx(0.3 * 0.2 + 0.2 * 0.3 + 0.2 * 0.4 + 2 * 0.3 * 0.4, rel=ROUND_OFF, abs=0)


def test_insertion_openings_lie_above_the_ramp_floor_between_its_side_walls():
    boxes = insertion_boxes()
    for kind, box in boxes.items():
        x_lo, y_lo, z_lo = box.box_min
        x_hi, y_hi, z_hi = box.box_max
        assert (x_lo, x_hi) == pytest.approx((-299.09 * MM, -229.81 * MM), abs=COORD_TOL)
        assert (z_lo, z_hi) == pytest.approx((570 * MM, 600 * MM), abs=COORDINATE_ROUND_OFF_M)
        s_lo, s_hi = THESIS_RAMP.s_at_x([x_lo, x_hi])
        assert 0.0 < s_lo < s_hi < 400 * MM  # over the ramp
        assert -75 * MM < y_lo < y_hi < 75 * MM  # between the side walls
        assert z_lo > THESIS_RAMP.floor_height_at_x(x_lo)  # the floor is highest at x_lo
        assert z_hi < THESIS_RAMP.floor_height_at_x(x_hi) + 150 * MM  # below the side walls' top
    assert boxes["large"].box_max[1] < 0 < boxes["small"].box_min[1]  # opposite halves


# --- every model ----------------------------------------------------------------------------

def test_each_model_has_the_walls_models_md_lists(all_models):
    walls = {"container", "ramp_floor", "ramp_side_walls", "ramp_back_wall"}
    assert set(all_models["A"]) == walls
    for model in "BCDEF":
        assert set(all_models[model]) == walls | {"disruptors"}


def test_every_model_mesh_is_welded_consistently_wound_and_nondegenerate(all_models):
    for model, meshes in all_models.items():
        for name, mesh in meshes.items():
            assert mesh_problems(mesh) == [], (model, name)


def test_export_model_stls_writes_every_wall_and_reads_back(tmp_path, all_models):
    paths = export_model_stls("F", tmp_path)
    assert set(paths) == set(all_models["F"])
    for name, path in paths.items():
        assert path.exists() and path.read_text().startswith("solid")  # ASCII, as LIGGGHTS reads
        back = read_stl(path)
        assert np.abs(back.triangles - all_models["F"][name].triangles).max() < 1e-9


# --- Zhang (2001) ---------------------------------------------------------------------------

def test_zhang_cylinder_is_240_mm_wide_400_mm_tall_floor_at_zero():
    meshes = zhang2001_meshes()
    mesh = meshes["container"]
    assert set(meshes) == {"container"}
    radius = np.linalg.norm(mesh.vertices[:, :2], axis=1)
    assert radius.max() == pytest.approx(120 * MM, abs=COORDINATE_ROUND_OFF_M)
    assert mesh.bounds[:, 2] == pytest.approx([0.0, 400 * MM], abs=COORDINATE_ROUND_OFF_M)
    assert mesh_problems(mesh) == []
    region = zhang2001_insertion_region()
    assert region["radius"] == pytest.approx(96 * MM, abs=COORDINATE_ROUND_OFF_M)
    assert region["axis_point"][2] == pytest.approx(200 * MM, abs=COORDINATE_ROUND_OFF_M)
    assert region["height"] == pytest.approx(20 * MM, abs=COORDINATE_ROUND_OFF_M)
