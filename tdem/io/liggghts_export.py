"""A case as a LIGGGHTS-PUBLIC 3.8 input deck: ``tdem export liggghts``.

:func:`liggghts_deck` turns a validated :class:`~tdem.case.CaseSpec` into the text of an input
deck plus the STL files of its mesh walls (nothing is written); :func:`export_liggghts` writes
them into a folder. The deck runs unchanged with ``liggghts -in in.tdem`` and
``mpirun -np N liggghts -in in.tdem`` and holds the same physics as tdem (``shared/spec/
contact-model.md``): ``pair_style gran model hertz tangential history`` with the case's Young's
moduli (times ``stiffness_scale``), Poisson ratios, restitution and friction per type pair,
tdem's resolved time step, run length, neighbour skin and snapshot interval, and a
``dump custom`` that :mod:`tdem.io.liggghts_import` reads back.

Atom types: one per ``[[particle_type]]`` (1 … n, in case order), then one per material used
by walls (n + 1 …). Whatever LIGGGHTS cannot express the same way is refused with a
:class:`LiggghtsExportError` naming the case key; differences that keep the physics but not the
exact numbers (tdem's default ``history_rotation = "rescale"``) become warnings, written into
the deck's header and returned.
"""
from __future__ import annotations

import math
import warnings as _warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdem.case import CaseSpec
from tdem.geometry.stl import stl_text
from tdem.io.liggghts_dialect import (LIGGGHTS_HARD_YOUNGS_LIMIT,  # the errors: this module's API too
                                      LIGGGHTS_SOFT_YOUNGS_LIMIT, UNUSED_PAIR_FRICTION, UNUSED_PAIR_RESTITUTION,
                                      LiggghtsExportError, LiggghtsExportWarning, check_supported, deck_number,
                                      identifier, insertion_seeds, mesh_precision, model_keywords, plane_axis)
from tdem.scene import build_scene, expected_impact_speed, steps_to_reach
from tdem.scene.insertion import MAX_ATTEMPTS_PER_PARTICLE  # fix insert `maxattempt`: the same tries as tdem
from tdem.scene.schedule import OutputSchedule
from tdem.scene.settling import SETTLED_FRACTION, SETTLED_MAX_SPEED, SETTLED_SPEED
from tdem.version import __version__

__all__ = ["DUMP_COLUMNS", "DECK_NAME", "LiggghtsDeck", "LiggghtsExportError", "LiggghtsExportWarning",
           "export_liggghts", "liggghts_deck", "write_deck"]


# The deck's file name inside the export folder, and where its dumps go (relative to the folder
# LIGGGHTS runs in, which must be the export folder: mesh paths are relative to it too).
DECK_NAME = "in.tdem"
MESH_FOLDER = "meshes"
DUMP_FOLDER = "post"
DUMP_PATTERN = "particles_*.dump"  # LIGGGHTS replaces * by the time step: one file per snapshot
FINAL_DUMP = "final.dump"  # the state at the end of the run (also when it stops settled)

# Per-atom columns of the dump (what tdem.io.liggghts_import needs; LIGGGHTS names).
DUMP_COLUMNS = ("id", "type", "radius", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz")

# "%.17g" writes a double so that it reads back bit for bit (LIGGGHTS' default %g keeps 6 digits).
DUMP_FLOAT_FORMAT = "%.17g"
INTEGER_DUMP_COLUMNS = frozenset({"id", "type"})


@dataclass(frozen=True)
class LiggghtsDeck:
    """An input deck before it is written: the deck's text, the STL text of each mesh wall
    (file name relative to the export folder → contents), and what the deck does."""

    text: str
    meshes: dict  # relative path → ASCII STL text
    warnings: tuple[str, ...]
    time_step: float  # s
    n_steps: int  # steps of the full run (fewer if it stops settled)
    dump_every: int  # steps between dumps
    atom_types: dict  # LIGGGHTS atom type → what it is ("particle type large", "wall material steel")
    dump_pattern: str = f"{DUMP_FOLDER}/{DUMP_PATTERN}"
    final_dump: str = f"{DUMP_FOLDER}/{FINAL_DUMP}"


def _atom_types(case: CaseSpec):
    """Atom types (1-based): particle types, then one per wall material. Returns
    (material name per type, description per type, type of each particle type, type of each
    wall material)."""
    materials, described = [], {}
    particle_type = {}
    for kind in case.particle_types:
        materials.append(kind.material)
        particle_type[kind.name] = len(materials)
        sizes = (f"d = {kind.sizes.smallest} m" if kind.sizes.is_fixed
                 else f"{kind.sizes.kind} d in [{kind.sizes.smallest}, {kind.sizes.largest}] m by {kind.sizes.by}")
        described[len(materials)] = f"particle type {kind.name!r} (material {kind.material!r}, {sizes})"
    wall_type = {}
    wall_materials = [wall.material for wall in case.plane_walls] + [mesh.material for mesh in case.mesh_walls]
    for material in wall_materials:
        if material not in wall_type:
            materials.append(material)
            wall_type[material] = len(materials)
            described[len(materials)] = f"walls of material {material!r}"
    return materials, described, particle_type, wall_type


def _pair_values(case: CaseSpec, materials: list[str], attribute: str, unused: float) -> list[float]:
    values = []
    for material_a in materials:
        for material_b in materials:
            try:
                values.append(getattr(case.interaction(material_a, material_b), attribute))
            except StopIteration:
                values.append(unused)
    return values


class _UniqueIds:
    """LIGGGHTS ids made from names, never the same twice (``a.b`` and ``a_b`` would be)."""

    def __init__(self):
        self.used = set()

    def __call__(self, prefix: str, name: str) -> str:
        base = f"{prefix}{identifier(name)}"
        candidate, suffix = base, 1
        while candidate in self.used:
            suffix += 1
            candidate = f"{base}_{suffix}"
        self.used.add(candidate)
        return candidate


@dataclass(frozen=True)
class _Schedule:
    """Steps of the run: time step (s), total steps, steps between dumps and between log lines
    (the run's own :class:`tdem.scene.schedule.OutputSchedule`, a dump at the end when it takes
    no snapshot)."""

    time_step: float
    n_steps: int
    dump_every: int
    log_every: int

    @classmethod
    def of(cls, case: CaseSpec, time_step: float) -> "_Schedule":
        run = OutputSchedule.of(case, time_step)
        return cls(time_step, run.total_steps, run.snapshot_every or run.total_steps,
                   min(run.log_every, run.total_steps))


def _setup_lines(case: CaseSpec, scene, n_types: int, youngs: list[float]) -> list[str]:
    low, high = case.simulation["domain_min"], case.simulation["domain_max"]
    lines = [
        "atom_style      granular",
        "atom_modify     map array",
        "boundary        " + " ".join("p" if axis in case.simulation["periodic"] else "f" for axis in "xyz")
        + "          # f: particles leaving the domain are deleted (tdem removes them too); p: periodic",
        "newton          off",
        "communicate     single vel yes",
        "units           si",
    ]
    if max(youngs) > LIGGGHTS_HARD_YOUNGS_LIMIT:
        lines.append(f"hard_particles  yes            # a Young's modulus above {LIGGGHTS_HARD_YOUNGS_LIMIT:g} Pa")
    if min(youngs) < LIGGGHTS_SOFT_YOUNGS_LIMIT:
        lines.append(f"soft_particles  yes            # a Young's modulus below {LIGGGHTS_SOFT_YOUNGS_LIMIT:g} Pa")
    return lines + [
        "",
        f"region          domain block {deck_number(low[0])} {deck_number(high[0])} {deck_number(low[1])} "
        f"{deck_number(high[1])} {deck_number(low[2])} {deck_number(high[2])} units box",
        f"create_box      {n_types} domain",
        f"neighbor        {deck_number(scene.skin)} bin     # tdem's neighbour skin, m",
        "neigh_modify    delay 0",
    ]


def _material_lines(case: CaseSpec, materials: list[str], youngs: list[float], time_step: float) -> list[str]:
    n_types = len(materials)
    poisson = [case.material(name).poisson_ratio for name in materials]
    model_words, model_options = model_keywords(case)
    lines = [
        "",
        "fix             m1 all property/global youngsModulus peratomtype " + " ".join(map(deck_number, youngs)),
        "fix             m2 all property/global poissonsRatio peratomtype " + " ".join(map(deck_number, poisson)),
        f"fix             m3 all property/global coefficientRestitution peratomtypepair {n_types} "
        + " ".join(map(deck_number, _pair_values(case, materials, "restitution", UNUSED_PAIR_RESTITUTION))),
        f"fix             m4 all property/global coefficientFriction peratomtypepair {n_types} "
        + " ".join(map(deck_number, _pair_values(case, materials, "friction", UNUSED_PAIR_FRICTION))),
    ]
    if case.contact["model"] == "hooke":
        speed = case.contact["characteristic_velocity"]
        if speed == "auto":
            speed = expected_impact_speed(case)
        lines.append(f"fix             m5 all property/global characteristicVelocity scalar {deck_number(speed)}")
    if case.contact["rolling"] != "none":
        lines.append(f"fix             m6 all property/global coefficientRollingFriction peratomtypepair {n_types} "
                     + " ".join(map(deck_number, _pair_values(case, materials, "rolling_friction", 0.0))))
    if case.contact["rolling"] == "epsd":
        lines.append(f"fix             m7 all property/global coefficientRollingViscousDamping peratomtypepair "
                     f"{n_types} " + " ".join(map(deck_number, _pair_values(case, materials, "rolling_viscous_damping",
                                                                        0.0))))
    lines += [
        "",
        f"pair_style      gran {model_words} {model_options}".rstrip(),
        "pair_coeff      * *",
        f"timestep        {deck_number(time_step)}",
    ]
    gravity = np.asarray(case.simulation["gravity"], dtype=float)
    g = float(np.linalg.norm(gravity))
    if g > 0:
        lines.append(f"fix             gravity all gravity {deck_number(g)} vector "
                     + " ".join(deck_number(component / g) for component in gravity))
    return lines


def _wall_lines(case: CaseSpec, wall_type_of: dict, ids: _UniqueIds) -> tuple[list[str], dict]:
    """Plane walls as primitive walls, mesh walls as STL + mesh/surface + one wall/gran."""
    model_words, model_options = model_keywords(case)
    lines, meshes = ([""] if case.plane_walls or case.mesh_walls else []), {}
    for index, wall in enumerate(case.plane_walls):
        axis = plane_axis(case, index, wall)
        lines.append(f"fix             {ids('wall_', wall.name)} all wall/gran {model_words} primitive "
                     f"type {wall_type_of[wall.material]} {'xyz'[axis]}plane {deck_number(wall.point[axis])} "
                     f"{model_options}".rstrip() + f"   # plane wall {wall.name!r}")
    mesh_ids = []
    for mesh in case.mesh_walls:
        mesh_id = ids("mesh_", mesh.name)
        file_name = f"{MESH_FOLDER}/{mesh_id[len('mesh_'):]}.stl"
        meshes[file_name] = stl_text(mesh.vertices, mesh.faces)  # LIGGGHTS reads ASCII STL only
        precision = mesh_precision(mesh)
        extra = f" precision {deck_number(precision)}" if precision is not None else ""
        lines.append(f"fix             {mesh_id} all mesh/surface file {file_name} type "
                     f"{wall_type_of[mesh.material]} curvature {deck_number(mesh.curvature_deg)}{extra}"
                     f"   # mesh wall {mesh.name!r}, {mesh.n_faces} triangles")
        mesh_ids.append(mesh_id)
    if mesh_ids:
        lines.append(f"fix             {ids('', 'mesh_walls')} all wall/gran {model_words} mesh n_meshes "
                     f"{len(mesh_ids)} meshes {' '.join(mesh_ids)} {model_options}".rstrip())
    return lines, meshes


def _particle_lines(case: CaseSpec, particle_type_of: dict) -> list[str]:
    """Explicit particles: atom ids 1, 2, ... in case order (tdem gives them ids 0, 1, ...)."""
    lines = [""] if case.particles else []
    atom_id = 0
    for block in case.particles:
        kind = next(k for k in case.particle_types if k.name == block.particle_type)
        density = case.material(kind.material).density
        for position, velocity, spin, diameter in zip(block.positions, block.velocities, block.angular_velocities,
                                                      block.diameters):
            atom_id += 1
            lines.append(f"create_atoms    {particle_type_of[kind.name]} single "
                         + " ".join(map(deck_number, position)) + " units box")
            lines.append(f"set             atom {atom_id} diameter {deck_number(diameter)} "
                         f"density {deck_number(density)} "
                         f"vx {deck_number(velocity[0])} vy {deck_number(velocity[1])} vz {deck_number(velocity[2])} "
                         f"omegax {deck_number(spin[0])} omegay {deck_number(spin[1])} omegaz {deck_number(spin[2])}")
    return lines


# A continuous size distribution goes to LIGGGHTS-PUBLIC 3.8 (whose particletemplate/sphere has
# only `radius constant`) as this many templates, one per equal share of the number distribution,
# each at the median of its share: the deck's sizes are the distribution's quantiles, not draws.
LIGGGHTS_SIZE_CLASSES = 20
# Draws of the continuous distribution whose quantiles make those classes (seeded: the deck is
# the same each time it is written).
LIGGGHTS_SIZE_SAMPLE = 200_000
LIGGGHTS_SIZE_SAMPLE_SEED = 20011


def liggghts_size_classes(sizes) -> tuple[list[float], list[float], str, str | None]:
    """A type's sizes as LIGGGHTS templates: (diameters m, weights, the particledistribution
    style, a warning or None). One diameter: itself. Discrete: its diameters and fractions, by
    LIGGGHTS' ``discrete/numberbased`` or ``discrete/massbased`` as the case says. Continuous:
    LIGGGHTS_SIZE_CLASSES number quantiles (classes of equal number share)."""
    import numpy as np

    if sizes.is_fixed:  # one template: LIGGGHTS' plain style, the deck as before sizes could vary
        return [sizes.smallest], [1.0], "discrete", None
    if sizes.kind == "discrete":
        style = "discrete/massbased" if sizes.by == "mass" else "discrete/numberbased"
        return list(sizes["diameters"]), list(sizes["fractions"]), style, None
    drawn = np.sort(sizes.draw(np.random.default_rng(LIGGGHTS_SIZE_SAMPLE_SEED), LIGGGHTS_SIZE_SAMPLE))
    middles = (np.arange(LIGGGHTS_SIZE_CLASSES) + 0.5) / LIGGGHTS_SIZE_CLASSES
    diameters = [float(d) for d in np.quantile(drawn, middles)]
    fractions = [1.0 / LIGGGHTS_SIZE_CLASSES] * LIGGGHTS_SIZE_CLASSES
    return (diameters, fractions, "discrete/numberbased",
            f"the {sizes.kind} distribution is written as {LIGGGHTS_SIZE_CLASSES} sizes of equal number share (its "
            "quantiles; LIGGGHTS-PUBLIC 3.8 templates have one radius each)")


def _region_line(region_id: str, region: dict) -> tuple[str, float]:
    """The `region` command of an insertion region and its thinnest extent (m)."""
    if "box_min" in region:
        low, high = region["box_min"], region["box_max"]
        line = (f"region          {region_id} block {deck_number(low[0])} {deck_number(high[0])} {deck_number(low[1])} "
                f"{deck_number(high[1])} {deck_number(low[2])} {deck_number(high[2])} units box")
        return line, min(b - a for a, b in zip(low, high))
    centre = region["axis_point"]
    line = (f"region          {region_id} cylinder z {deck_number(centre[0])} {deck_number(centre[1])} "
            f"{deck_number(region['radius'])} {deck_number(centre[2])} {deck_number(centre[2] + region['height'])} units box")
    return line, min(2.0 * region["radius"], region["height"])


def _insertion_lines(case: CaseSpec, particle_type_of: dict, time_step: float):
    """Each stream as template + distribution + insert/rate/region. Returns (lines, warnings,
    the step at which the last stream has finished)."""
    lines, found = [], []
    classes = [liggghts_size_classes(next(k for k in case.particle_types if k.name == insertion.particle_type).sizes)
               for insertion in case.insertions]
    extra_templates = sum(len(diameters) - 1 for diameters, _, _, _ in classes)
    all_seeds = insertion_seeds(case.simulation["seed"], 3 * len(case.insertions) + extra_templates)
    # three per stream (a one-size stream's deck as before sizes could vary), then the further templates'
    seeds, template_seeds = iter(all_seeds[:3 * len(case.insertions)]), iter(all_seeds[3 * len(case.insertions):])
    end_step = 0
    for index, insertion in enumerate(case.insertions):
        stream = index + 1
        where = f"[[insertion]] #{stream}"
        kind = next(k for k in case.particle_types if k.name == insertion.particle_type)
        density = case.material(kind.material).density
        region_line, thinnest = _region_line(f"insertion_{stream}", insertion.region)
        all_in = "yes"
        if thinnest < kind.sizes.largest:
            all_in = "no"
            found.append(f"{where}.region is thinner than a particle ({thinnest} m < d = {kind.sizes.largest} m): tdem "
                         "puts the centres on its mid-plane, LIGGGHTS (all_in no) anywhere in it")
        diameters, fractions, style, size_warning = classes[index]
        if size_warning:
            found.append(f"[[particle_type]] {kind.name!r}.diameter: {size_warning}")
        # one particle per insertion event, as tdem inserts each particle when it falls due
        insert_every = max(1, int(math.floor(1.0 / (insertion.rate * time_step))))
        start_step = max(1, steps_to_reach(insertion.start, time_step))
        per_event = insertion.rate * insert_every * time_step
        end_step = max(end_step, start_step + int(insertion.count / per_event) * insert_every)  # fix_insert.cpp
        template, distribution, inserter = next(seeds), next(seeds), next(seeds)
        templates = [f"template_{stream}" + (f"_{k + 1}" if len(diameters) > 1 else "") for k in range(len(diameters))]
        lines += [
            "",
            f"# {where}: {insertion.count} x {kind.name!r} at {insertion.rate} /s from t = {insertion.start} s; "
            f"one event every {insert_every} steps ({per_event:.3g} particles each)",
            region_line,
        ]
        for k, (name, diameter) in enumerate(zip(templates, diameters)):
            seed = template if k == 0 else next(template_seeds)  # LIGGGHTS: a prime above 10 000 each
            lines.append(f"fix             {name} all particletemplate/sphere {seed} atom_type "
                         f"{particle_type_of[kind.name]} density constant {deck_number(density)} "
                         f"radius constant {deck_number(0.5 * diameter)}")
        lines += [
            f"fix             distribution_{stream} all particledistribution/{style} {distribution} {len(templates)} "
            + " ".join(f"{name} {deck_number(fraction)}" for name, fraction in zip(templates, fractions)),
            f"fix             insertion_{stream} all insert/rate/region seed {inserter} distributiontemplate "
            f"distribution_{stream} nparticles {insertion.count} particlerate {deck_number(insertion.rate)} "
            f"insert_every {insert_every} start {start_step} overlapcheck yes all_in {all_in} "
            f"maxattempt {MAX_ATTEMPTS_PER_PARTICLE} verbose no vel constant "
            + " ".join(map(deck_number, insertion.velocity)) + f" region insertion_{stream}",
        ]
    if any(insertion.shortfall == "make_up" for insertion in case.insertions):
        found.append("LIGGGHTS skips a particle it cannot place in its region within maxattempt tries and "
                     "goes on at the stated rate, so a crowded stream lasts longer; this case's streams make "
                     "it up as soon as there is room ([[insertion]].shortfall = \"make_up\"): set "
                     "shortfall = \"skip\" for LIGGGHTS' rule")
    return lines, found, end_step


def _run_lines(case: CaseSpec, schedule: _Schedule, columns: tuple[str, ...], insertion_end_step: int) -> list[str]:
    """Integration, thermo output, the dumps and the run (with tdem's settling check)."""
    dump_format = " ".join("%d" if column in INTEGER_DUMP_COLUMNS else DUMP_FLOAT_FORMAT for column in columns)
    lines = [
        "",
        "fix             integrate all nve/sphere",
        "compute         rotational_energy all erotate/sphere",
        "variable        speed_squared atom \"vx*vx+vy*vy+vz*vz\"",
        f"variable        slow atom \"v_speed_squared < {deck_number(SETTLED_SPEED ** 2)}\"",
        "compute         n_slow all reduce sum v_slow",
        "compute         max_speed_squared all reduce max v_speed_squared",
        "thermo_style    custom step atoms ke c_rotational_energy c_n_slow c_max_speed_squared",
        f"thermo          {schedule.log_every}",
        "thermo_modify   lost ignore norm no",
        "",
        f"shell           mkdir {DUMP_FOLDER}",
        f"dump            particles all custom {schedule.dump_every} {DUMP_FOLDER}/{DUMP_PATTERN} {' '.join(columns)}",
        f"dump_modify     particles sort id format \"{dump_format}\"",
    ]
    if case.simulation["stop_when_settled"]:
        # tdem's settling check: at a log line after every stream has finished, stop when at least
        # SETTLED_FRACTION of the particles are slower than SETTLED_SPEED and none is faster than
        # SETTLED_MAX_SPEED. The chunks run with `pre no`: no set-up pass between them, so the
        # steps are those of one run.
        chunks, remainder = divmod(schedule.n_steps, schedule.log_every)
        lines += [
            "",
            f"# stop when settled: at least {SETTLED_FRACTION} of the particles slower than {SETTLED_SPEED} m/s "
            f"and none faster than {SETTLED_MAX_SPEED} m/s, checked every {schedule.log_every} steps after "
            f"insertion ends (step {insertion_end_step})",
            f"variable        insertion_done equal step>={insertion_end_step}",
            "variable        slow_fraction equal c_n_slow/(atoms+(atoms==0))+(atoms==0)",
            "variable        max_speed_squared equal c_max_speed_squared*(atoms>0)",
            "run             0 post no",
            f"variable        chunk loop {chunks}",
            "label           settle_loop",
            f"run             {schedule.log_every} pre no post no",
            f"if              \"${{insertion_done}} && ${{slow_fraction}} >= {SETTLED_FRACTION} && "
            f"${{max_speed_squared}} < {deck_number(SETTLED_MAX_SPEED ** 2)}\" then \"jump SELF settled\"",
            "next            chunk",
            "jump            SELF settle_loop",
        ]
        if remainder:
            lines.append(f"run             {remainder} pre no post no")
        lines.append("label           settled")
    else:
        lines += ["", f"run             {schedule.n_steps}"]
    lines.append(f"write_dump      all custom {DUMP_FOLDER}/{FINAL_DUMP} {' '.join(columns)} "
                 f"modify sort id format \"{dump_format}\"")
    return lines


def _header(case: CaseSpec, scene, schedule: _Schedule, found: list[str], described: dict) -> list[str]:
    simulation = case.simulation
    until = ", or until settled" if simulation["stop_when_settled"] else ""
    header = [
        f"# LIGGGHTS-PUBLIC 3.8 input deck written by tdem {__version__} from case {case.name!r}",
        f"# ({case.source}). Run it in this folder:",
        f"#   liggghts -in {DECK_NAME}            or     mpirun -np 4 liggghts -in {DECK_NAME}",
        f"# Dumps: {DUMP_FOLDER}/{DUMP_PATTERN} every {schedule.dump_every} steps and {DUMP_FOLDER}/{FINAL_DUMP}; "
        "read them back with",
        f"#   tdem import liggghts {DUMP_FOLDER}/*.dump --case CASE.toml --out RUN_DIR",
        f"# Time step {deck_number(schedule.time_step)} s ({scene.step.rayleigh_fraction:.3g} T_R; `tdem check` prints "
        f"the Rayleigh and Hertz times), {schedule.n_steps} steps ({simulation['duration']} s{until}).",
    ]
    if simulation["stiffness_scale"] != 1.0:
        header.append(f"# Young's moduli are the case's times stiffness_scale = {simulation['stiffness_scale']!r}.")
    header += [f"# WARNING: {text}" for text in found]
    header.append("# Atom types: " + "; ".join(f"{t} = {what}" for t, what in described.items()))
    return header + [""]


def liggghts_deck(case: CaseSpec, extra_dump_columns: tuple[str, ...] = ()) -> LiggghtsDeck:
    """The LIGGGHTS input deck of ``case`` (text and STL meshes; nothing is written).

    ``extra_dump_columns``: more per-atom LIGGGHTS dump keywords (e.g. ``("fx", "fy", "fz")``)
    after :data:`DUMP_COLUMNS`. Raises :class:`LiggghtsExportError` for what cannot be
    expressed."""
    found = check_supported(case)
    scene = build_scene(case)
    schedule = _Schedule.of(case, scene.step.time_step)
    materials, described, particle_type_of, wall_type_of = _atom_types(case)
    youngs = [case.material(name).youngs_modulus * case.simulation["stiffness_scale"] for name in materials]
    wall_lines, meshes = _wall_lines(case, wall_type_of, _UniqueIds())
    insertion_lines, insertion_warnings, insertion_end_step = _insertion_lines(case, particle_type_of,
                                                                               schedule.time_step)
    found += insertion_warnings
    lines = (_setup_lines(case, scene, len(materials), youngs)
             + _material_lines(case, materials, youngs, schedule.time_step)
             + wall_lines
             + _particle_lines(case, particle_type_of)
             + insertion_lines
             + _run_lines(case, schedule, DUMP_COLUMNS + tuple(extra_dump_columns), insertion_end_step))
    text = "\n".join(_header(case, scene, schedule, found, described) + lines) + "\n"
    return LiggghtsDeck(text, meshes, tuple(found), schedule.time_step, schedule.n_steps, schedule.dump_every,
                        described)


def write_deck(case: CaseSpec, out_dir, extra_dump_columns: tuple[str, ...] = ()) -> tuple[Path, LiggghtsDeck]:
    """Write ``out_dir/in.tdem`` and ``out_dir/meshes/*.stl``; returns the deck's path and the
    :class:`LiggghtsDeck` (its warnings included)."""
    deck = liggghts_deck(case, extra_dump_columns)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for relative, text in deck.meshes.items():
        path = out_dir / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="ascii")
    deck_path = out_dir / DECK_NAME
    deck_path.write_text(deck.text, encoding="utf-8")
    return deck_path, deck


def export_liggghts(case: CaseSpec, out_dir) -> Path:
    """Write the LIGGGHTS deck of ``case`` into ``out_dir`` (``in.tdem`` + ``meshes/*.stl``) and
    return the deck's path. Each difference from tdem's physics is also issued as a
    :class:`LiggghtsExportWarning` (and written into the deck's header); what LIGGGHTS cannot
    express raises :class:`LiggghtsExportError`."""
    deck_path, deck = write_deck(case, out_dir)
    for text in deck.warnings:
        _warnings.warn(text, LiggghtsExportWarning, stacklevel=2)
    return deck_path
