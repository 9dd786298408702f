"""Parametric geometry builders (triangle meshes, SI metres) for the thesis scenes; installed as
``tdem.geometry``.

Modules: ``primitives`` (plates, boxes, cylinders, extruded polylines), ``ramp`` (the inclined
chute and its floor coordinates F(s, y)), ``disruptors`` (slanted, semicircle, edge),
``models`` (Models A–F, disruptor complexity, insertion boxes), ``zhang`` (the Zhang 2001
cylinder), ``registry`` (builders by name), ``stl`` and ``export`` (STL files),
``mesh_checks`` (is a mesh fit to be a wall).
"""

from .disruptors import (
    DISRUPTOR_HEIGHT_M,
    DisruptorElement,
    disruptor_element,
    disruptor_mesh,
    edge_element,
    floor_length_of_plate_mesh,
    semicircle_element,
    slanted_element,
)
from .export import export_meshes_stl, export_model_stls
from .mesh_checks import mesh_problems
from .models import (
    MODEL_ELEMENTS,
    MODEL_NAMES,
    THESIS_COMPLEXITY_MM,
    InsertionBox,
    container_mesh,
    disruptor_complexity_mm,
    insertion_boxes,
    model_A,
    model_B,
    model_C,
    model_D,
    model_E,
    model_F,
    model_disruptor_mesh,
    model_meshes,
    model_summary,
)
from .primitives import (
    closed_box,
    convex_polygon_plate,
    horizontal_polyline_plate,
    merge_meshes,
    open_top_box,
    quad_plate,
    rectangle_plate,
    vertical_cylinder,
    vertical_extrusion,
    welded_mesh,
)
from .ramp import THESIS_RAMP, Ramp, ramp_back_wall_mesh, ramp_floor_mesh, ramp_side_walls_mesh
from .registry import BUILDERS, build_scene_meshes, builder_names, builder_parameters
from .stl import read_stl, write_stl
from .zhang import zhang2001_container_mesh, zhang2001_insertion_region, zhang2001_meshes

__all__ = [name for name in dir() if not name.startswith("_")]
