"""Mesh primitives, the builder registry and STL files."""

import math

import numpy as np
import pytest
import trimesh

from tdem.geometry import (
    BUILDERS,
    build_scene_meshes,
    builder_names,
    builder_parameters,
    closed_box,
    convex_polygon_plate,
    horizontal_polyline_plate,
    mesh_problems,
    open_top_box,
    quad_plate,
    read_stl,
    vertical_cylinder,
    welded_mesh,
    write_stl,
)
from tdem.geometry.mesh_checks import WELD_TOLERANCE_M, weld
from tolerances import COORDINATE_ROUND_OFF_M, ROUND_OFF


# --- plates ---------------------------------------------------------------------------------

def test_quad_plate_is_two_triangles_with_normal_by_corner_order():
    plate = quad_plate([(0, 0, 0), (1, 0, 0), (1, 2, 0), (0, 2, 0)])
    assert len(plate.faces) == 2 and len(plate.vertices) == 4
    assert plate.area == pytest.approx(2.0, rel=ROUND_OFF, abs=0)
    assert np.allclose(plate.face_normals, (0, 0, 1), rtol=0, atol=ROUND_OFF)
    assert mesh_problems(plate) == []


def test_quad_plate_turns_toward_facing():
    plate = quad_plate([(0, 0, 0), (1, 0, 0), (1, 2, 0), (0, 2, 0)], facing=(0, 0, -1))
    assert np.allclose(plate.face_normals, (0, 0, -1), rtol=0, atol=ROUND_OFF)


@pytest.mark.parametrize(
    "corners",
    [
        [(0, 0, 0), (1, 0, 0), (1, 1, 0.1), (0, 1, 0)],  # not planar
        [(0, 0, 0), (1, 1, 0), (1, 0, 0), (0, 1, 0)],  # corners out of order (bow tie)
        [(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0)],  # three corners on a line
    ],
)
def test_quad_plate_rejects_bad_corners(corners):
    with pytest.raises(ValueError):
        quad_plate(corners)


def test_convex_polygon_with_collinear_points_has_no_degenerate_triangle():
    # a wall whose left edge carries a vertex where a lower neighbouring wall ends
    pentagon = [(0, 0, 0), (0.3, 0, 0), (0.3, 0, 0.4), (0, 0, 0.4), (0, 0, 0.3)]
    plate = convex_polygon_plate(pentagon)
    assert plate.area == pytest.approx(0.3 * 0.4, rel=ROUND_OFF, abs=0)
    assert mesh_problems(plate) == []
    # collinear points on two opposite sides: no corner fan works, a centre vertex is added
    hexagon = [(0, 0, 0), (1, 0, 0), (1, 0, 0.5), (1, 0, 1), (0, 0, 1), (0, 0, 0.5)]
    plate = convex_polygon_plate(hexagon)
    assert plate.area == pytest.approx(1.0, rel=ROUND_OFF, abs=0)
    assert mesh_problems(plate) == []


def test_welded_mesh_merges_coincident_vertices_and_rejects_degenerate_triangles():
    triangles = np.array([[(0, 0, 0), (1, 0, 0), (1, 1, 0)], [(0, 0, 0), (1, 1, 0), (0, 1, 0)]], dtype=float)
    mesh = welded_mesh(triangles.reshape(-1, 3), np.arange(6).reshape(2, 3))
    assert len(mesh.vertices) == 4
    with pytest.raises(ValueError, match="degenerate"):  # three points on a line
        welded_mesh([(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
    with pytest.raises(ValueError, match="degenerate"):  # a vertex welded onto another
        welded_mesh([(0, 0, 0), (1, 0, 0), (1e-12, 0, 0)], [(0, 1, 2)])


def test_welding_joins_close_vertices_across_any_grid_and_in_chains():
    """Vertices 0.4 nm apart weld wherever they sit (a rounding grid would split a pair that
    straddles one of its lines), and a chain of such pairs becomes one vertex; 2 nm stays two.
    The simulator's walls (tdem.case.wall_mesh) and a case's default tolerance use this same rule."""
    from tdem.case import WALL_KEYS
    from tdem.case.wall_mesh import wall_mesh

    gap = 0.4 * WELD_TOLERANCE_M
    straddling = [(0.5 * WELD_TOLERANCE_M - 0.5 * gap, 0, 0), (0.5 * WELD_TOLERANCE_M + 0.5 * gap, 0, 0)]
    vertices, _ = weld(straddling, np.zeros((0, 3)))
    assert len(vertices) == 1
    chain = [(k * gap, 0, 0) for k in range(5)]  # ends 1.6 nm apart, each link 0.4 nm
    assert len(weld(chain, np.zeros((0, 3)))[0]) == 1
    assert len(weld([(0, 0, 0), (5 * gap, 0, 0)], np.zeros((0, 3)))[0]) == 2
    assert WALL_KEYS["weld_tolerance"].default == WELD_TOLERANCE_M
    square = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (1 + gap, 1, 0)]
    wall = wall_mesh("square", "steel", square, [(0, 1, 2), (0, 4, 3)])
    assert len(wall.vertices) == 4 and wall.open_edges == 4  # the two triangles share their diagonal


# --- boxes ----------------------------------------------------------------------------------

def test_closed_box_is_watertight_with_outward_normals_and_its_volume():
    box = closed_box((0, 0, 0), (0.1, 0.2, 0.3))
    assert mesh_problems(box, require_watertight=True) == []
    assert len(box.faces) == 12
    assert box.volume == pytest.approx(0.1 * 0.2 * 0.3, rel=ROUND_OFF, abs=0)  # positive: outward


def test_open_top_box_has_the_wall_heights_it_is_given():
    heights = {"x_min": 0.1, "x_max": 0.2, "y_min": 0.3, "y_max": 0.4}
    box = open_top_box(0.0, 1.0, 0.0, 1.0, heights)
    assert mesh_problems(box) == []
    centres, tops = box.triangles_center, box.triangles[:, :, 2].max(axis=1)
    assert tops[np.isclose(centres[:, 0], 0.0, rtol=0, atol=COORDINATE_ROUND_OFF_M)].max() == pytest.approx(0.1, abs=COORDINATE_ROUND_OFF_M)
    assert tops[np.isclose(centres[:, 0], 1.0, rtol=0, atol=COORDINATE_ROUND_OFF_M)].max() == pytest.approx(0.2, abs=COORDINATE_ROUND_OFF_M)
    assert tops[np.isclose(centres[:, 1], 0.0, rtol=0, atol=COORDINATE_ROUND_OFF_M)].max() == pytest.approx(0.3, abs=COORDINATE_ROUND_OFF_M)
    assert tops[np.isclose(centres[:, 1], 1.0, rtol=0, atol=COORDINATE_ROUND_OFF_M)].max() == pytest.approx(0.4, abs=COORDINATE_ROUND_OFF_M)
    assert box.area == pytest.approx(1.0 + 0.1 + 0.2 + 0.3 + 0.4, rel=ROUND_OFF, abs=0)


def test_open_top_box_is_conforming_where_walls_of_different_heights_meet():
    box = open_top_box(0.0, 1.0, 0.0, 1.0, {"x_min": 0.5, "x_max": 1.0, "y_min": 1.0, "y_max": 1.0})
    # every interior edge is shared by exactly two triangles; the boundary is the rim only
    edges, counts = np.unique(box.edges_sorted, axis=0, return_counts=True)
    assert counts.max() == 2
    boundary = edges[counts == 1]
    rim_z = box.vertices[boundary][:, :, 2]
    vertical = np.isclose(rim_z[:, 0], rim_z[:, 1], rtol=0, atol=COORDINATE_ROUND_OFF_M) == False  # noqa: E712
    # only the two corner edges above the low wall, from 0.5 to 1.0, are vertical boundary edges
    assert vertical.sum() == 2
    assert np.allclose(np.sort(rim_z[vertical], axis=1), [[0.5, 1.0], [0.5, 1.0]], rtol=0, atol=COORDINATE_ROUND_OFF_M)


def test_open_top_box_rejects_missing_wall_heights():
    with pytest.raises(ValueError, match="missing"):
        open_top_box(0, 1, 0, 1, {"x_min": 1.0})


# --- extrusions and cylinders ---------------------------------------------------------------

def test_polyline_plate_is_vertical_two_sided_and_of_the_right_area():
    plate = horizontal_polyline_plate([(0, 0), (0.03, 0.04), (0.06, 0.0)], base_z=0.1, height=0.06)
    assert mesh_problems(plate) == []
    assert plate.area == pytest.approx(0.1 * 0.06, rel=ROUND_OFF, abs=0)
    assert plate.bounds[:, 2] == pytest.approx([0.1, 0.16], abs=COORDINATE_ROUND_OFF_M)
    assert np.abs(plate.face_normals[:, 2]).max() < 1e-12
    assert not plate.is_watertight  # a zero-thickness plate encloses nothing


def test_tall_narrow_panels_are_split_into_bands():
    plate = horizontal_polyline_plate([(0, 0), (0.002, 0.0)], base_z=0.0, height=0.06, max_aspect_ratio=4.0)
    assert len(plate.faces) == 2 * math.ceil(0.06 / (4 * 0.002))
    assert len(horizontal_polyline_plate([(0, 0), (0.002, 0.0)], 0.0, 0.06, max_aspect_ratio=None).faces) == 2


def test_capped_cylinder_is_watertight_and_close_to_pi_r2_h():
    cylinder = vertical_cylinder(0.1, 0.2, segments=128, cap_top=True, normals_inward=False)
    assert mesh_problems(cylinder, require_watertight=True) == []
    polygon_area = 0.5 * 128 * 0.1**2 * math.sin(2 * math.pi / 128)
    assert cylinder.volume == pytest.approx(polygon_area * 0.2, rel=ROUND_OFF, abs=0)


def test_open_cylinder_container_has_inward_normals_and_n_segments():
    cylinder = vertical_cylinder(0.12, 0.4, segments=32, max_aspect_ratio=None)
    assert mesh_problems(cylinder) == []
    assert len(cylinder.faces) == 32 * 2 + 32  # side panels + floor fan
    side = np.abs(cylinder.face_normals[:, 2]) < 1e-9
    radial = cylinder.triangles_center[side].copy()
    radial[:, 2] = 0.0
    assert np.all(np.einsum("ij,ij->i", cylinder.face_normals[side], radial) < 0)  # inward
    assert np.allclose(cylinder.face_normals[~side], (0, 0, 1), rtol=0, atol=ROUND_OFF)  # floor faces up, into the cup


# --- registry -------------------------------------------------------------------------------

def test_registry_names_include_the_thesis_scenes_and_the_primitives():
    names = set(builder_names())
    primitives = {"zhang2001", "box", "closed_box", "plate", "cylinder", "polyline_plate"}
    assert {f"model_{m}" for m in "ABCDEF"} | primitives <= names
    assert set(BUILDERS) == names


@pytest.mark.parametrize(
    "name, params, keys",
    [
        ("model_F", {}, {"container", "ramp_floor", "ramp_side_walls", "ramp_back_wall", "disruptors"}),
        ("model_A", {}, {"container", "ramp_floor", "ramp_side_walls", "ramp_back_wall"}),
        ("zhang2001", {"segments": 48}, {"container"}),
        ("box", {"x_min": 0, "x_max": 1, "y_min": 0, "y_max": 1, "wall_heights": 0.5}, {"box"}),
        ("closed_box", {"bounds_min": [0, 0, 0], "bounds_max": [1, 1, 1]}, {"closed_box"}),
        ("plate", {"corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]}, {"plate"}),
        ("cylinder", {"radius": 0.1, "height": 0.2, "segments": 16}, {"cylinder"}),
        ("polyline_plate", {"points": [[0, 0], [0.1, 0]], "base_z": 0.0, "height": 0.05}, {"polyline_plate"}),
    ],
)
def test_every_builder_makes_sound_meshes_from_case_file_values(name, params, keys):
    meshes = build_scene_meshes(name, **params)
    assert set(meshes) == keys
    for mesh in meshes.values():
        assert isinstance(mesh, trimesh.Trimesh)
        assert mesh_problems(mesh) == []


def test_registry_rejects_unknown_builders_and_parameters_with_the_reason():
    with pytest.raises(ValueError, match="unknown geometry builder 'model_G'"):
        build_scene_meshes("model_G")
    with pytest.raises(ValueError, match="semicircle_segments"):
        build_scene_meshes("model_F", segments=48)
    with pytest.raises(ValueError, match="x_max"):
        build_scene_meshes("box", x_min=0.0)
    with pytest.raises(ValueError, match="24"):
        build_scene_meshes("model_C", semicircle_segments=8)
    assert builder_parameters("model_F") == {"semicircle_segments": 24, "container_length": 0.3}


# --- STL ------------------------------------------------------------------------------------

def test_stl_round_trip_preserves_vertices_within_1e_9_m(tmp_path):
    meshes = build_scene_meshes("model_F")
    for name, mesh in meshes.items():
        back = read_stl(write_stl(mesh, tmp_path / f"{name}.stl"))
        assert len(back.vertices) == len(mesh.vertices)  # welded again on reading
        assert len(back.faces) == len(mesh.faces)
        assert np.abs(back.triangles - mesh.triangles).max() < 1e-9
        assert np.allclose(back.face_normals, mesh.face_normals, rtol=0, atol=ROUND_OFF)


def test_binary_stl_keeps_float32_precision(tmp_path):
    mesh = build_scene_meshes("zhang2001")["container"]
    back = read_stl(write_stl(mesh, tmp_path / "c.stl", ascii=False))
    assert np.abs(back.triangles - mesh.triangles).max() < 1e-7
