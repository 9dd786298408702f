"""Analysis of packings (coordination, RDF, packing density, Voronoi, segregation): plain NumPy/SciPy, no Taichi.

Main entry points: :func:`analyze_run` (a run folder -> analysis.json, report.md, plots/*.png) and
:func:`compare_runs` (several run folders -> one markdown table beside the thesis' values).
"""
from .analyze import analyze_run, compute_analysis
from .compare import compare_runs
from .contacts import contact_pairs, coordination_numbers, wall_contacts
from .density import packing_density, vertical_profiles
from .rdf import radial_distribution, type_rdfs
from .regions import BoxRegion, CylinderRegion, bed_surface_height, default_control_region
from .runfile import Packing, read_run
from .segregation import lacey_index, mean_vertical_position
from .voronoi import local_packing_density, radical_cells

__all__ = [
    "analyze_run", "compute_analysis", "compare_runs", "contact_pairs", "coordination_numbers", "wall_contacts",
    "packing_density", "vertical_profiles", "radial_distribution", "type_rdfs", "BoxRegion", "CylinderRegion",
    "bed_surface_height", "default_control_region", "Packing", "read_run", "lacey_index",
    "mean_vertical_position", "local_packing_density", "radical_cells",
]
