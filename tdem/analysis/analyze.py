"""``analyze_run``: every quantity of a run's final packing, written as analysis.json, report.md and
plots/*.png in the run folder (layout: shared/spec/interfaces.md).

In a periodic domain (the case's ``[simulation] periodic``) every quantity counts the periodic
images (contacts and RDF by the minimum image, densities and cells across the periodic faces) and
analysis.json says so under ``"periodic"``. Where a type's case draws its diameters from a
distribution, the quantities are also had per size class (``"size_classes"``:
:mod:`.size_classes`) and each such type's sieve curve is set beside its distribution's
(``"size_distribution"``: :mod:`.size_distribution`). A run with neither gets neither key.
"""
from __future__ import annotations

from pathlib import Path

from tdem.analysis import contacts as cn
from tdem.analysis.density import packing_density, vertical_profiles
from tdem.analysis.rdf import RDF_RANGE_DIAMETERS, THESIS_BIN_WIDTH_DIAMETERS, type_rdfs
from tdem.analysis.regions import (Region, bed_surface_height, clipped_to_period, default_control_region,
                                   particle_extent_box, scene_container)
from tdem.analysis.report import write_report
from tdem.analysis.segregation import lacey_index, mean_vertical_position
from tdem.analysis.size_classes import DEFAULT_QUANTILE_CLASSES, class_packing, has_size_distribution, size_classes
from tdem.analysis.size_distribution import size_distribution_comparison
from tdem.analysis.voronoi import local_packing_density
from tdem.io.packing import Packing, StoredRun, read_run
from tdem.io.run_folder import RunFile, finite_json, read_removed, write_json

PROFILE_SLAB_DIAMETERS = 1.0  # vertical profile slab thickness, in largest diameters


def default_tessellation_domain(case_name: str, run: StoredRun, boundary: str = "exclude",
                                container: Region | None = None) -> Region:
    """Container of the radical tessellation: the container interior of the thesis scenes (else the
    box spanned by the particles), from the floor up to the bed surface ("exclude") or up to the
    highest particle top ("clip", so that the clipped cells hold every particle).

    The lid at the bed surface matters: a top-surface cell can be closed by a neighbour lying a little
    higher and stay inside the container walls, yet be many times a bulk cell (the thesis removed
    such cells with a 0.001 m³ cut, 4.4.2); with the lid every cell reaching above the surface is a
    boundary cell. ``container``: the scene's container interior if already known
    (:func:`.regions.scene_container`). Along a periodic side of the domain: the whole period."""
    packing = run.packing
    top = (bed_surface_height(packing) if boundary == "exclude"
           else float((packing.position[:, 2] + packing.radius).max()))
    container = container or scene_container(case_name, run.mesh_walls)
    if container is not None:
        return clipped_to_period(container.with_z(container.z_range[0], top), packing.periodic)
    extent = particle_extent_box(packing)
    return clipped_to_period(extent.with_z(extent.lo[2], top), packing.periodic)


def size_class_analysis(packing: Packing, type_sizes: dict, pairs, walls: cn.WallContacts,
                        include_wall_contacts: bool, contact_tolerance: float, control_region: Region,
                        profile_region: Region, slab_m: float, rdf_bin_width_diameters: float,
                        rdf_range_diameters: float, rdf_edge_correction: str, bins_m=None,
                        quantile_classes: int = DEFAULT_QUANTILE_CLASSES) -> dict:
    """The per-type quantities of :func:`compute_analysis` with the size classes as the types
    (:mod:`.size_classes`): mean and partial CN from the same contacts, mean heights, the Lacey
    index of each class, the vertical profiles and each class's RDF (lengths in the class's mean
    diameter), in the same regions."""
    classes = size_classes(2.0 * packing.radius, type_sizes, bins_m, quantile_classes)
    by_class = class_packing(packing, classes)
    present = by_class.present_types()
    rdfs = type_rdfs(by_class, control_region, rdf_bin_width_diameters, rdf_range_diameters, rdf_edge_correction,
                     pairs=False)
    return {"method": classes.method, "classes": classes.describe(),
            "coordination": cn.coordination_numbers(by_class, pairs, walls.per_particle, include_wall_contacts,
                                                    contact_tolerance),
            "mean_vertical_position_m": mean_vertical_position(by_class),
            "lacey": {name: lacey_index(by_class, profile_region, type_name=name) for name in present},
            "vertical_profile": vertical_profiles(by_class, profile_region, slab_m),
            "rdf": rdfs}


def compute_analysis(run: StoredRun, contact_tolerance: float = 0.0, include_wall_contacts: bool = False,
                     control_region: Region | None = None, tessellation_domain: Region | None = None,
                     voronoi_boundary: str = "exclude", rdf_edge_correction: str = "shell",
                     rdf_bin_width_diameters: float = THESIS_BIN_WIDTH_DIAMETERS,
                     rdf_range_diameters: float = RDF_RANGE_DIAMETERS, voronoi: bool = True,
                     size_bins_m=None, size_quantile_classes: int = DEFAULT_QUANTILE_CLASSES) -> dict:
    """All quantities of ``run``'s packing as a JSON-ready dict (the analysis.json content).

    size_bins_m: diameter bin edges (m) of the size classes; default: the listed diameters of
    discrete sizes, else ``size_quantile_classes`` number quantiles (:mod:`.size_classes`)."""
    packing = run.packing
    names = packing.present_types()
    contact = (run.case or {}).get("contact", {})
    result: dict = {"case_name": run.case_name, "time_s": run.time_s,
                    "history_rotation": contact.get("history_rotation"),
                    "n_particles": {"all": packing.n, **{n: int(packing.mask_of(n).sum()) for n in names}},
                    "type_diameter_m": {n: float(2 * packing.radius[packing.mask_of(n)].mean()) for n in names}}
    if packing.periodic is not None:
        box = packing.periodic
        result["periodic"] = {"axes": list(box.axis_names), "domain_min_m": box.lo.tolist(),
                              "domain_max_m": box.hi.tolist(), "period_m": [float(box.period[a]) for a in box.axes]}
    pairs = cn.contact_pairs(packing.position, packing.radius, contact_tolerance, packing.periodic)
    walls = cn.wall_contacts(packing.position, packing.radius, run.plane_walls, run.mesh_walls, contact_tolerance)
    result["coordination"] = cn.coordination_numbers(packing, pairs, walls.per_particle, include_wall_contacts,
                                                     contact_tolerance)
    result["coordination"]["n_contacts"] = int(len(pairs))
    result["coordination_histogram"] = cn.coordination_histograms(packing, pairs)
    result["wall_contacts"] = {
        "total": int(walls.per_particle.sum()), "per_wall": walls.per_wall,
        "mean_per_particle": {"all": float(walls.per_particle.mean()) if packing.n else 0.0,
                              **{n: float(walls.per_particle[packing.mask_of(n)].mean()) for n in names}},
        "included_in_coordination": bool(include_wall_contacts)}
    if run.case_name.lower().startswith("zhang") and contact_tolerance != cn.ZHANG2001_CONTACT_TOLERANCE:
        zhang_pairs = cn.contact_pairs(packing.position, packing.radius, cn.ZHANG2001_CONTACT_TOLERANCE,
                                       packing.periodic)
        result["coordination_zhang_tolerance"] = cn.coordination_numbers(
            packing, zhang_pairs, tolerance=cn.ZHANG2001_CONTACT_TOLERANCE)

    container = scene_container(run.case_name, run.mesh_walls)  # None for cases other than the thesis'
    if control_region is None:
        control_region, why = default_control_region(run.case_name, packing, container)
    else:
        why = "given by the caller"
    result["bed_surface_m"] = bed_surface_height(packing)
    result["packing_density"] = {"global": packing_density(packing, control_region),
                                 "control_volume_m3": control_region.volume,
                                 "control_region": control_region.describe(), "control_region_choice": why}
    if voronoi:
        domain = tessellation_domain or default_tessellation_domain(run.case_name, run, voronoi_boundary, container)
        result["local_packing_density"] = local_packing_density(packing, domain, voronoi_boundary)["summary"]
    result["mean_vertical_position_m"] = mean_vertical_position(packing)
    slab = PROFILE_SLAB_DIAMETERS * 2.0 * float(packing.radius.max())
    profile_region = clipped_to_period(
        control_region.with_z(min(control_region.z_range[0], float((packing.position[:, 2] - packing.radius).min())),
                              result["bed_surface_m"]), packing.periodic)
    result["segregation"] = {"lacey": lacey_index(packing, profile_region),
                             "vertical_profile": vertical_profiles(packing, profile_region, slab)}
    rdfs = type_rdfs(packing, control_region, rdf_bin_width_diameters, rdf_range_diameters, rdf_edge_correction)
    result["rdf"] = {k: v for k, v in rdfs.items() if k in names}
    result["rdf_pairs"] = {k: v for k, v in rdfs.items() if k not in names}
    result["rdf_settings"] = {"bin_width_diameters": rdf_bin_width_diameters, "range_diameters": rdf_range_diameters,
                              "edge_correction": rdf_edge_correction, "region": control_region.describe()}
    if has_size_distribution(run.type_sizes):
        result["size_classes"] = size_class_analysis(
            packing, run.type_sizes, pairs, walls, include_wall_contacts, contact_tolerance, control_region,
            profile_region, slab, rdf_bin_width_diameters, rdf_range_diameters, rdf_edge_correction,
            size_bins_m, size_quantile_classes)
        result["size_distribution"] = size_distribution_comparison(packing, run.type_sizes)
    return finite_json(result)


def _left_domain(run_dir: Path) -> dict:
    """``{"left_domain": ..., "run_status": ...}``: how the run ended (``/final``'s status:
    settled, completed, interrupted, ...) and the particles that left the simulation domain during the run —
    for a tdem run each one's time (s) and position (m) from its log; for a LIGGGHTS run imported
    (tdem.io.liggghts_import) how many vanished between its dumps; nothing when not known."""
    with RunFile(run_dir) as run:
        final = run.read("final", datasets=()) if run.has_final() else {}
        status = {"run_status": run.final_status()} if run.final_status() else {}
    if "source" in final:
        return {"left_domain": {"count": int(final.get("removed", 0))}, **status}
    if not (run_dir / "log.jsonl").is_file():
        return {}
    left = read_removed(run_dir)
    return {"left_domain": {"count": len(left), "time_s": [particle["time"] for particle in left],
                            "position_m": [particle["position"] for particle in left]}, **status}


def analyze_run(run_dir: str | Path, contact_tolerance: float = 0.0, *, include_wall_contacts: bool = False,
                control_region: Region | None = None, tessellation_domain: Region | None = None,
                voronoi_boundary: str = "exclude", rdf_edge_correction: str = "shell",
                rdf_bin_width_diameters: float = THESIS_BIN_WIDTH_DIAMETERS,
                rdf_range_diameters: float = RDF_RANGE_DIAMETERS,
                thesis_tables: str | Path | None = None, write: bool = True, plots: bool = True,
                size_bins_m=None, size_quantile_classes: int = DEFAULT_QUANTILE_CLASSES) -> dict:
    """Analyse ``RUN_DIR/run.h5``'s ``/final`` state; write ``analysis.json``, ``report.md`` and
    ``plots/*.png`` into RUN_DIR (unless ``write=False``) and return the analysis dict.

    contact_tolerance: contact when centre distance ≤ (r_i + r_j)(1 + tolerance); 0 = thesis/LIGGGHTS.
    include_wall_contacts: add wall contacts to each particle's CN (default: reported apart).
    control_region: BoxRegion/CylinderRegion for the global packing density and the RDF
        (default per case: see :func:`.regions.default_control_region`).
    tessellation_domain: container of the radical tessellation (default: the scene's container).
    voronoi_boundary: "exclude" cells touching the container or open top (default) or "clip" them.
    rdf_edge_correction: "shell" (exact shell-volume fraction, default), "guard", "none" (thesis eq. 19).
    thesis_tables: path of thesis_tables.json (default: the copy inside the package).
    size_bins_m, size_quantile_classes: the size classes of a run whose types have size
        distributions (:func:`compute_analysis`).
    """
    run_dir = Path(run_dir)
    run = read_run(run_dir)
    analysis = compute_analysis(run, contact_tolerance, include_wall_contacts, control_region, tessellation_domain,
                                voronoi_boundary, rdf_edge_correction, rdf_bin_width_diameters, rdf_range_diameters,
                                size_bins_m=size_bins_m, size_quantile_classes=size_quantile_classes)
    analysis.update(_left_domain(run_dir))
    if write:
        write_json(run_dir / "analysis.json", analysis)
        write_report(run_dir, analysis, thesis_tables=thesis_tables, plots=plots)
    return analysis
