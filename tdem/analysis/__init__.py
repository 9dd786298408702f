"""Analysis of packings (coordination, RDF, packing density, Voronoi, segregation): plain NumPy/SciPy, no Taichi.

Main entry points: :func:`analyze_run` (a run folder -> analysis.json, report.md, plots/*.png) and
:func:`compare_runs` (several run folders -> one markdown table beside the thesis' values).

Modules: :mod:`~tdem.analysis.analyze` (every quantity of a run, ``analysis.json``),
:mod:`~tdem.analysis.contacts` (coordination numbers), :mod:`~tdem.analysis.rdf` (radial
distribution), :mod:`~tdem.analysis.density` (packing density, vertical profiles),
:mod:`~tdem.analysis.voronoi` (radical Voronoi cells, local packing density),
:mod:`~tdem.analysis.segregation` (Lacey index, mean heights), :mod:`~tdem.analysis.regions` and
:mod:`~tdem.analysis.intersections` (control regions, exact sphere–region volumes),
:mod:`~tdem.analysis.size_classes` (the
per-type quantities by size class), :mod:`~tdem.analysis.size_distribution` (sieve curves, settled
against asked), :mod:`~tdem.analysis.compare` (runs beside the thesis, verdicts),
:mod:`~tdem.analysis.thesis` (the thesis' tables), :mod:`~tdem.analysis.report` and
:mod:`~tdem.analysis.plots` (report.md, plots). The run folder is read through :mod:`tdem.io.packing`
(the packing, its periodic sides and its types' size distributions).
"""
from tdem.analysis.analyze import analyze_run, compute_analysis
from tdem.analysis.compare import compare_runs
from tdem.analysis.contacts import contact_pairs, coordination_numbers, wall_contacts
from tdem.analysis.density import packing_density, vertical_profiles
from tdem.analysis.rdf import radial_distribution, type_rdfs
from tdem.analysis.regions import BoxRegion, CylinderRegion, bed_surface_height, default_control_region
from tdem.analysis.segregation import lacey_index, mean_vertical_position
from tdem.analysis.size_classes import size_classes
from tdem.analysis.size_distribution import size_distribution_comparison
from tdem.analysis.voronoi import local_packing_density, radical_cells
from tdem.io.packing import Packing, read_run

__all__ = [
    "analyze_run", "compute_analysis", "compare_runs", "contact_pairs", "coordination_numbers", "wall_contacts",
    "packing_density", "vertical_profiles", "radial_distribution", "type_rdfs", "BoxRegion", "CylinderRegion",
    "bed_surface_height", "default_control_region", "Packing", "read_run", "lacey_index",
    "mean_vertical_position", "local_packing_density", "radical_cells", "size_classes", "size_distribution_comparison",
]
