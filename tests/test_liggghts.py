"""LIGGGHTS interoperability: the exported deck, the dump import, and cross-validation.

Always run: the decks of Model F and Zhang 2001 hold the case's physics (materials, pair
coefficients, time step, walls, insertion, dump); refused cases name the key; dumps read back
into a run folder that tdem analyses; the CLI entries.

Run when the ``liggghts`` binary is installed (`.ci/run` installs the Debian package), skipped
with the reason otherwise: tdem and LIGGGHTS 3.8 on the same case — collisions and rolling
resistance agree to 1e-13 of the scene's scales (measured: at most 9.4e-15), a sphere rolling
across a two-triangle mesh and over its edge to 1e-11 (measured: 1.1e-12, the force), a
small pour gives the same bed statistics, and a crowded insertion stream with LIGGGHTS' shortfall
rule fills as LIGGGHTS' does.
"""
import argparse
import copy
import glob
import math
import os
import shlex
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from tdem.case import load_case, parse_case
from tdem.cli.liggghts import add_export_target, add_import_command
from tdem.io.liggghts_dump import DumpError, read_dump_frames
from tdem.io.liggghts_export import (DECK_NAME, DUMP_COLUMNS, LiggghtsExportError, LiggghtsExportWarning,
                                  export_liggghts, liggghts_deck, write_deck)
from tdem.io.liggghts_import import LiggghtsImportError, import_liggghts
from tdem.contact.mechanics import hertz_contact_time
from tdem.scene import build_scene, steps_for_duration
from tdem.study.verification import impact_case, incline_case
from tolerances import ROUND_OFF

CASES = Path(__file__).resolve().parent.parent / "cases"
LIGGGHTS = shutil.which("liggghts")
NO_LIGGGHTS = "LIGGGHTS not installed (apt-get install liggghts): cross-validation skipped"


def needs_liggghts(test):
    """Mark a test that runs LIGGGHTS (``-m liggghts`` selects them): skipped with the reason
    where the ``liggghts`` command is missing."""
    return pytest.mark.liggghts(pytest.mark.skipif(LIGGGHTS is None, reason=NO_LIGGGHTS)(test))
# Longest a LIGGGHTS run of these small scenes may take, s.
LIGGGHTS_TIMEOUT = 300


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------
def commands(text: str) -> list[list[str]]:
    """The deck's commands as word lists (quotes resolved, comments dropped)."""
    return [words for words in (shlex.split(line, comments=True) for line in text.splitlines()) if words]


def command(text: str, *head: str) -> list[list[str]]:
    """Every command of the deck that starts with ``head`` (e.g. ``"fix", "m1"``)."""
    return [words for words in commands(text) if tuple(words[:len(head)]) == head]


def fix_of_style(text: str, style: str) -> list[list[str]]:
    return [words for words in command(text, "fix") if words[3] == style]


def keyword_value(words: list[str], keyword: str, count: int = 1):
    index = words.index(keyword)
    values = words[index + 1: index + 1 + count]
    return values[0] if count == 1 else values


def with_overrides(case, **overrides):
    """The same case re-validated with dotted overrides (``simulation__duration=...``)."""
    return parse_case(copy.deepcopy(case.resolved), source=case.source,
                      overrides={key.replace("__", "."): value for key, value in overrides.items()})


def run_liggghts(deck_dir: Path, processes: int = 1):
    """Run the deck in its folder; fail with the log's tail if LIGGGHTS fails. (LIGGGHTS 3.8
    crashes reading an STL with ``-screen none``, so the screen output goes to a file.) Without
    LIGGGHTS the calling test is skipped with the reason, also if it lacks the mark."""
    if LIGGGHTS is None:
        pytest.skip(NO_LIGGGHTS)
    launcher = [LIGGGHTS, "-in", DECK_NAME, "-log", "log.liggghts"]
    with open(deck_dir / "screen.txt", "w") as screen:
        result = subprocess.run(launcher, cwd=deck_dir, stdout=screen, stderr=subprocess.STDOUT,
                                timeout=LIGGGHTS_TIMEOUT)
    if result.returncode != 0:
        tail = (deck_dir / "screen.txt").read_text()[-2000:]
        pytest.fail(f"LIGGGHTS failed (exit {result.returncode}) on {deck_dir / DECK_NAME}:\n{tail}")


def periodic_frames(deck_dir: Path):
    return read_dump_frames(sorted(glob.glob(str(deck_dir / "post" / "particles_*.dump"))))


def write_dump(path: Path, frames):
    """A dump custom text file of (step, columns dict) frames, as LIGGGHTS writes it."""
    lines = []
    for step, columns in frames:
        n = len(columns["id"])
        lines += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS ff ff ff",
                  "-1 1", "-1 1", "-1 1", "ITEM: ATOMS " + " ".join(columns) + " "]
        for k in range(n):
            lines.append(" ".join(repr(int(v[k])) if name in ("id", "type") else repr(float(v[k]))
                                  for name, v in columns.items()) + " ")
    path.write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------------------------------
# the exported decks (always run)
# ------------------------------------------------------------------------------------------
def test_model_F_deck_holds_the_case_physics(tmp_path):
    case = load_case(CASES / "model_F.toml")
    scene = build_scene(case)
    deck_path, deck = write_deck(case, tmp_path / "deck")
    text = deck_path.read_text()
    scale = case.simulation["stiffness_scale"]
    assert command(text, "atom_style") == [["atom_style", "granular"]]
    assert command(text, "units") == [["units", "si"]]
    # types: large, small, then the wall material
    assert command(text, "create_box")[0][1] == "3"
    youngs = [float(v) for v in fix_of_style(text, "property/global")[0][6:]]
    expected_youngs = [case.material(m).youngs_modulus * scale for m in ("grain", "grain", "wall")]
    assert youngs == expected_youngs
    restitution_fix = next(w for w in fix_of_style(text, "property/global") if w[4] == "coefficientRestitution")
    restitution = np.array([float(v) for v in restitution_fix[7:]]).reshape(3, 3)
    friction_fix = next(w for w in fix_of_style(text, "property/global") if w[4] == "coefficientFriction")
    friction = np.array([float(v) for v in friction_fix[7:]]).reshape(3, 3)
    type_materials = [kind.material for kind in case.particle_types] + ["wall"]
    for a in range(3):
        for b in range(3):
            if "grain" in (type_materials[a], type_materials[b]):  # the pairs that touch
                interaction = case.interaction(type_materials[a], type_materials[b])
                assert restitution[a, b] == interaction.restitution and friction[a, b] == interaction.friction
    assert command(text, "pair_style") == [["pair_style", "gran", "model", "hertz", "tangential", "history"]]
    assert float(command(text, "timestep")[0][1]) == scene.step.time_step
    assert float(command(text, "neighbor")[0][1]) == scene.skin
    assert deck.dump_every == round(case.output["snapshot_interval"] / scene.step.time_step)
    # every mesh wall as an STL that reads back to the same triangles, all in one wall/gran
    surfaces = fix_of_style(text, "mesh/surface")
    assert len(surfaces) == len(case.mesh_walls) == 5
    import trimesh
    for words, mesh in zip(surfaces, case.mesh_walls):
        loaded = trimesh.load(str(deck_path.parent / keyword_value(words, "file")), force="mesh", process=False)
        assert np.array_equal(np.asarray(loaded.vertices)[np.asarray(loaded.faces)], mesh.vertices[mesh.faces])
        assert keyword_value(words, "type") == "3"
    wall = fix_of_style(text, "wall/gran")
    assert len(wall) == 1 and keyword_value(wall[0], "n_meshes") == "5"
    # the two streams: count, rate, velocity, their regions
    inserts = fix_of_style(text, "insert/rate/region")
    assert [int(keyword_value(w, "nparticles")) for w in inserts] == [i.count for i in case.insertions]
    assert [float(keyword_value(w, "particlerate")) for w in inserts] == [i.rate for i in case.insertions]
    assert [tuple(map(float, keyword_value(w, "constant", 3))) for w in inserts] == [i.velocity for i in case.insertions]
    for insertion, words in zip(case.insertions, inserts):
        region = command(text, "region", keyword_value(words, "region"))[0]
        bounds = [float(v) for v in region[3:9]]
        assert bounds == [insertion.region[key][axis] for axis in range(3) for key in ("box_min", "box_max")]
    seeds = [int(w[4]) for w in fix_of_style(text, "particletemplate/sphere")] + \
            [int(keyword_value(w, "seed")) for w in inserts]
    assert len(set(seeds)) == len(seeds) and all(seed > 10000 for seed in seeds)
    gravity = command(text, "fix", "gravity")[0]
    assert np.allclose(float(gravity[4]) * np.array([float(v) for v in keyword_value(gravity, "vector", 3)]),
                       case.simulation["gravity"], rtol=1e-15, atol=0.0)
    dump = command(text, "dump")[0]
    assert dump[3] == "custom" and int(dump[4]) == deck.dump_every and tuple(dump[6:]) == DUMP_COLUMNS
    # stops when settled, like tdem: a loop of runs and a final dump
    assert command(text, "label", "settled") and command(text, "write_dump")
    # tdem's default history rotation is not LIGGGHTS': said in the header and returned
    assert any("history_rotation" in warning for warning in deck.warnings)
    assert "# WARNING: contact.history_rotation" in text
    # and so is its insertion rule, until the case asks for LIGGGHTS' own
    assert any("shortfall" in warning for warning in deck.warnings)
    skipping = with_overrides(case, **{"insertion[0]__shortfall": "skip", "insertion[1]__shortfall": "skip"})
    assert not any("shortfall" in warning for warning in liggghts_deck(skipping).warnings)


def test_zhang_deck_inserts_into_a_cylinder_and_shares_the_glass_type(tmp_path):
    case = load_case(CASES / "zhang2001.toml")
    deck = liggghts_deck(case)
    text = deck.text
    # one particle type and the walls' material (glass, the same material) as a second type
    assert command(text, "create_box")[0][1] == "2"
    restitution_fix = next(w for w in fix_of_style(text, "property/global") if w[4] == "coefficientRestitution")
    assert [float(v) for v in restitution_fix[7:]] == [case.interaction("glass", "glass").restitution] * 4
    region = case.insertions[0].region
    words = command(text, "region", "insertion_1")[0]
    assert words[2:4] == ["cylinder", "z"]
    assert [float(v) for v in words[4:9]] == [region["axis_point"][0], region["axis_point"][1], region["radius"],
                                              region["axis_point"][2], region["axis_point"][2] + region["height"]]
    mesh_fix = fix_of_style(text, "mesh/surface")
    assert len(mesh_fix) == 1 and float(keyword_value(mesh_fix[0], "curvature")) == case.mesh_walls[0].curvature_deg
    assert "zhang_container.stl" in keyword_value(mesh_fix[0], "file")
    # the shipped Zhang spheres are 6 GPa: above LIGGGHTS' default 1 GPa limit, so hard_particles
    youngs = case.material("glass").youngs_modulus * case.simulation["stiffness_scale"]
    from tdem.io.liggghts_dialect import LIGGGHTS_HARD_YOUNGS_LIMIT

    assert bool(command(text, "hard_particles")) == (youngs > LIGGGHTS_HARD_YOUNGS_LIMIT)


def test_contact_options_and_plane_walls_reach_the_deck():
    case = impact_case("wall", contact={"limit_force": True, "tangential_damping": False,
                                        "history_rotation": "project"})
    deck = liggghts_deck(case)
    pair = command(deck.text, "pair_style")[0]
    wall = fix_of_style(deck.text, "wall/gran")[0]
    for words in (pair, wall):
        assert keyword_value(words, "limitForce") == "on"
        assert keyword_value(words, "tangential_damping") == "off"
    assert keyword_value(wall, "zplane") == "0.0" and keyword_value(wall, "type") == "2"
    assert deck.warnings == ()
    # explicit particles with their velocity
    particle = case.particles[0]
    created = command(deck.text, "create_atoms")[0]
    assert tuple(map(float, created[3:6])) == particle.positions[0]
    settings = command(deck.text, "set", "atom", "1")[0]
    assert float(keyword_value(settings, "vz")) == particle.velocities[0][2]


def test_what_liggghts_cannot_express_is_refused_naming_the_key():
    base = impact_case("wall", contact={"history_rotation": "project"})
    tilted = copy.deepcopy(base.resolved)
    tilted["wall"][0]["plane"]["normal"] = [0.0, 0.6, 0.8]
    tilted["wall"][0]["plane"]["point"] = [0.0, 0.0, -0.05]  # tilted below the spheres, touching none
    with pytest.raises(LiggghtsExportError, match=r"plane\.normal.*not along x, y or z"):
        liggghts_deck(parse_case(tilted, source="<tilted>"))
    cohesive = copy.deepcopy(base.resolved)
    cohesive["contact"]["cohesion"] = "van_der_waals"
    cohesive["interaction"][1]["hamaker_constant"] = 1e-19
    with pytest.raises(LiggghtsExportError, match=r"\[contact\]\.cohesion.*no LIGGGHTS 3\.8 counterpart"):
        liggghts_deck(parse_case(cohesive, source="<cohesive>"))
    inelastic = copy.deepcopy(base.resolved)
    inelastic["interaction"][0]["restitution"] = 0.03
    with pytest.raises(LiggghtsExportError, match=r"restitution.*0\.05 < coefficientRestitution"):
        liggghts_deck(parse_case(inelastic, source="<inelastic>"))


def test_export_warns_about_tdems_default_history_rotation(tmp_path):
    with pytest.warns(LiggghtsExportWarning, match="history_rotation"):
        deck_path = export_liggghts(impact_case("sphere"), tmp_path)
    assert deck_path == tmp_path / DECK_NAME and "# WARNING" in deck_path.read_text()


# ------------------------------------------------------------------------------------------
# the import (always run: dumps written here in LIGGGHTS' format)
# ------------------------------------------------------------------------------------------
def fcc_dump_columns(case, displacement=0.0):
    positions = np.asarray(case.particles[0].positions) + displacement
    n = len(positions)
    radius = 0.5 * case.particle_types[0].diameter
    return {"id": np.arange(1, n + 1), "type": np.ones(n), "radius": np.full(n, radius),
            "x": positions[:, 0], "y": positions[:, 1], "z": positions[:, 2],
            "vx": np.zeros(n), "vy": np.zeros(n), "vz": np.full(n, -displacement),
            "omegax": np.zeros(n), "omegay": np.zeros(n), "omegaz": np.zeros(n)}


def test_dumps_import_into_a_run_folder_that_analyses_like_tdems(tmp_path):
    from tdem.analysis import analyze_run
    from scenes import lattice_bed_case

    case = lattice_bed_case("fcc", columns=5, layers=6, duration=0.01)
    dt = build_scene(case).step.time_step
    n_steps = steps_for_duration(case.simulation["duration"], dt)
    # two steps in one file, the last in another (as periodic + final dumps), given as a pattern
    write_dump(tmp_path / "particles_a.dump", [(0, fcc_dump_columns(case, 1e-3)), (100, fcc_dump_columns(case, 5e-4))])
    write_dump(tmp_path / "particles_b.dump", [(n_steps, fcc_dump_columns(case))])
    run_dir = import_liggghts([tmp_path / "particles_*.dump"], case, tmp_path / "run")
    with h5py.File(run_dir / "run.h5") as h5:
        assert sorted(h5["snapshots"]) == ["000000", "000001", "000002"]
        assert h5["snapshots/000001"].attrs["time"] == 100 * dt
        assert h5["final"].attrs["status"] == "completed"
        assert np.array_equal(h5["final/id"][()], np.arange(len(case.particles[0].positions)))
        assert np.array_equal(h5["final/position"][()], np.asarray(case.particles[0].positions))
        assert h5["final/velocity"][()][:, 2].max() == 0.0
    # tdem's analysis of the imported bed counts the lattice's touching pairs (brute force here)
    tolerance = 1e-9  # relative: lattice neighbours touch up to round-off
    analysis = analyze_run(run_dir, contact_tolerance=tolerance, plots=False)
    positions = np.asarray(case.particles[0].positions)
    distance = np.linalg.norm(positions[:, None] - positions[None], axis=2)
    touching = np.count_nonzero(distance <= case.particle_types[0].diameter * (1 + tolerance)) - len(positions)
    assert analysis["n_particles"]["all"] == len(positions)
    assert analysis["coordination"]["all"] == pytest.approx(touching / len(positions), rel=ROUND_OFF, abs=0)
    assert analysis["left_domain"] == {"count": 0}  # every particle of the first dump is in the last
    assert (run_dir / "report.md").is_file()


def test_dumps_of_another_case_are_refused(tmp_path):
    from scenes import lattice_bed_case

    case = lattice_bed_case("fcc", columns=3, layers=2)
    columns = fcc_dump_columns(case)
    wrong_type = dict(columns, type=np.full(len(columns["id"]), 2.0))
    write_dump(tmp_path / "type.dump", [(0, wrong_type)])
    with pytest.raises(LiggghtsImportError, match="type 2.*1 particle types"):
        import_liggghts([tmp_path / "type.dump"], case, tmp_path / "run1")
    wrong_radius = dict(columns, radius=columns["radius"] * 1.5)
    write_dump(tmp_path / "radius.dump", [(0, wrong_radius)])
    with pytest.raises(LiggghtsImportError, match="radius.*not of this case"):
        import_liggghts([tmp_path / "radius.dump"], case, tmp_path / "run2")
    missing = {name: values for name, values in columns.items() if not name.startswith("omega")}
    write_dump(tmp_path / "columns.dump", [(0, missing)])
    with pytest.raises(LiggghtsImportError, match="lacks the columns omegax omegay omegaz"):
        import_liggghts([tmp_path / "columns.dump"], case, tmp_path / "run3")
    (tmp_path / "cut.dump").write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n5\n")
    with pytest.raises(DumpError, match="cut short"):
        read_dump_frames([tmp_path / "cut.dump"])


def test_cli_entries_export_and_import(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="tdem")
    subparsers = parser.add_subparsers(dest="command")
    export = subparsers.add_parser("export")
    add_export_target(export.add_subparsers(dest="export_format"))
    add_import_command(subparsers)

    args = parser.parse_args(["export", "liggghts", str(CASES / "zhang2001.toml"), "--out", str(tmp_path / "deck"),
                              "--set", "simulation.duration=0.01"])
    assert args.handler(args) == 0
    text = (tmp_path / "deck" / DECK_NAME).read_text()
    dt = build_scene(load_case(CASES / "zhang2001.toml")).step.time_step
    assert "# Time step" in text and f"{steps_for_duration(0.01, dt)} steps" in text
    assert "history_rotation" in capsys.readouterr().err

    args = parser.parse_args(["export", "liggghts", "--model", "F", "--out", str(tmp_path / "deck_F")])
    assert args.handler(args) == 0 and (tmp_path / "deck_F" / "meshes" / "thesis_container.stl").is_file()

    from scenes import lattice_bed_case
    case = lattice_bed_case("fcc", columns=3, layers=2)
    case_file = tmp_path / "bed.toml"
    from tdem.case import resolved_toml
    case_file.write_text(resolved_toml(case))
    write_dump(tmp_path / "bed.dump", [(0, fcc_dump_columns(load_case(case_file)))])
    args = parser.parse_args(["import", "liggghts", str(tmp_path / "bed.dump"), "--case", str(case_file),
                              "--out", str(tmp_path / "run"), "--quiet"])
    assert args.handler(args) == 0 and (tmp_path / "run" / "run.h5").is_file()


# ------------------------------------------------------------------------------------------
# cross-validation against LIGGGHTS (needs the binary)
# ------------------------------------------------------------------------------------------
# Steps between compared states.
COMPARE_EVERY = 5
# Relative to the scene's length, speed and force scales: what the two codes' round-off allows
# (measured 9.4e-15 and 1.1e-12 over the compared steps), with a factor of ten to spare.
CONTACT_RELATIVE_TOLERANCE = 1e-13
MESH_RELATIVE_TOLERANCE = 1e-11


def compare_trajectories(case, deck_dir, extra_columns=()):
    """Run tdem and LIGGGHTS on ``case``; the largest differences of position, velocity, spin
    (and force, with ``extra_columns``) over all dumped steps, with the states compared."""
    from tdem.run.simulation import Simulation

    write_deck(case, deck_dir, extra_dump_columns=extra_columns)
    run_liggghts(deck_dir)
    frames = periodic_frames(deck_dir)
    sim = Simulation(case)
    differences = {"position": 0.0, "velocity": 0.0, "angular_velocity": 0.0, "force": 0.0}
    states = []
    masses = sim.scene.type_mass
    for frame in frames:
        sim.advance(frame.step - sim.step_count)
        ours = sim.particles(["position", "velocity", "angular_velocity", "force", "particle_id", "particle_type"])
        order = np.argsort(ours["particle_id"])
        theirs = {"position": frame.vectors("x", "y", "z"), "velocity": frame.vectors("vx", "vy", "vz"),
                  "angular_velocity": frame.vectors("omegax", "omegay", "omegaz")}
        if "fx" in extra_columns:
            # LIGGGHTS' f includes gravity (fix gravity), tdem's force is the contacts' only
            weight = masses[ours["particle_type"][order]][:, None] * np.asarray(case.simulation["gravity"])
            theirs["force"] = frame.vectors("fx", "fy", "fz") - weight
        for key, value in theirs.items():
            differences[key] = max(differences[key], float(np.abs(ours[key][order] - value).max()))
        states.append((frame.step, {key: ours[key][order] for key in ours}, theirs))
    return differences, states


def oblique_pair_case(angle_deg=35.0, speed=1.0):
    """Two spheres (10 and 14 mm, spinning) meeting at ``angle_deg`` between the line of centres
    and their relative velocity, out of every coordinate plane, with friction and damping."""
    base = impact_case("sphere", speed=speed, restitution=0.5, friction=0.3, other_diameter=0.014,
                       contact={"history_rotation": "project"})
    raw = copy.deepcopy(base.resolved)
    first, second = raw["particles"]
    radii = [0.5 * t["diameter"] for t in raw["particle_type"]]
    dt = build_scene(base).step.time_step
    angle, tilt = math.radians(angle_deg), math.radians(20.0)
    direction = np.array([math.cos(angle), math.sin(angle) * math.cos(tilt), math.sin(angle) * math.sin(tilt)])
    separation = sum(radii) + 3 * speed * dt * math.cos(angle)
    first["positions"] = [(-0.5 * separation * direction).tolist()]
    second["positions"] = [(0.5 * separation * direction).tolist()]
    first["angular_velocities"] = [[20.0, -35.0, 50.0]]
    second["angular_velocities"] = [[-10.0, 15.0, 25.0]]
    return parse_case(raw, source="<oblique pair>")


def contact_steps(case) -> int:
    """1.5 Hertz contact times of the scene's first contact, in steps (covers the whole contact)."""
    scene = build_scene(case)
    speed = float(np.linalg.norm(scene.initial_velocity[0] - (scene.initial_velocity[1]
                                                              if len(scene.initial_velocity) > 1 else 0.0)))
    radius, mass = scene.type_radius[scene.initial_type], scene.type_mass[scene.initial_type]
    if len(radius) == 2:
        r_eff, m_eff = radius.prod() / radius.sum(), mass.prod() / mass.sum()
        youngs = scene.type_pairs.effective_youngs[tuple(scene.initial_type)]
    else:
        r_eff, m_eff, youngs = radius[0], mass[0], scene.wall_pairs.effective_youngs[0, 0]
    return int(1.5 * hertz_contact_time(m_eff, r_eff, youngs, speed) / scene.step.time_step) + 10


COLLISIONS = {
    "head-on pair": lambda: impact_case("sphere", speed=1.0, restitution=0.5, friction=0.3,
                                        contact={"history_rotation": "project"}),
    "oblique pair": oblique_pair_case,
    "oblique on a plane": lambda: impact_case("wall", speed=1.0, angle_deg=40.0, restitution=0.5, friction=0.3,
                                              contact={"history_rotation": "project"}),
    "oblique on a plane, limitForce, no tangential damping": lambda: impact_case(
        "wall", speed=1.0, angle_deg=40.0, restitution=0.5, friction=0.3,
        contact={"history_rotation": "project", "limit_force": True, "tangential_damping": False}),
    "oblique on a plane, Hooke": lambda: impact_case(
        "wall", speed=1.0, angle_deg=40.0, restitution=0.5, friction=0.3,
        contact={"history_rotation": "project", "model": "hooke"}),
    "head-on pair, Hooke": lambda: impact_case("sphere", speed=1.0, restitution=0.5, friction=0.3,
                                               contact={"history_rotation": "project", "model": "hooke"}),
}


@needs_liggghts
@pytest.mark.parametrize("scene", list(COLLISIONS))
def test_collisions_agree_with_liggghts(scene, tmp_path):
    base = COLLISIONS[scene]()
    dt = build_scene(base).step.time_step
    case = with_overrides(base, simulation__duration=contact_steps(base) * dt,
                          output__snapshot_interval=COMPARE_EVERY * dt)
    differences, states = compare_trajectories(case, tmp_path / "deck")
    tables = build_scene(case)
    speed = float(np.abs(tables.initial_velocity).max()) * (2.0 if len(tables.initial_velocity) == 2 else 1.0)
    diameter = 2.0 * float(tables.type_radius.min())
    relative = {"position": differences["position"] / diameter, "velocity": differences["velocity"] / speed,
                "angular_velocity": differences["angular_velocity"] * 0.5 * diameter / speed}
    print(f"\n{scene}: {len(states)} states over {states[-1][0]} steps, largest relative differences "
          + ", ".join(f"{key} {value:.2e}" for key, value in relative.items()))
    # the contact happened and ended: velocities changed by a good part of the impact speed
    first, last = states[0][2], states[-1][2]
    assert np.abs(last["velocity"] - first["velocity"]).max() > 0.3 * speed
    if not scene.startswith("head-on pair"):
        assert np.abs(last["angular_velocity"] - first["angular_velocity"]).max() > 0.1 * speed / diameter
    assert all(value <= CONTACT_RELATIVE_TOLERANCE for value in relative.values()), relative


ROLLING_STEPS = 4000


@needs_liggghts
@pytest.mark.parametrize("rolling", ["cdt", "epsd"])
def test_rolling_resistance_agrees_with_liggghts(rolling, tmp_path):
    """A sphere rolling on a plane, slowed by rolling resistance (μ_r = 0.2; EPSD with viscous
    damping 0.3), step by step beside LIGGGHTS' rolling_model_cdt.h / rolling_model_epsd.h."""
    speed, radius = 0.05, 0.005
    interaction = {"rolling_friction": 0.2}
    if rolling == "epsd":
        interaction["rolling_viscous_damping"] = 0.3
    base = incline_case(0.0, friction=0.5, restitution=0.5, contact={"rolling": rolling, "history_rotation": "project"},
                        interaction=interaction, velocity=(speed, 0.0, 0.0),
                        angular_velocity=(0.0, speed / radius, 0.0))
    dt = build_scene(base).step.time_step
    case = with_overrides(base, simulation__duration=ROLLING_STEPS * dt, output__snapshot_interval=COMPARE_EVERY * dt)
    differences, states = compare_trajectories(case, tmp_path / "deck")
    relative = {"position": differences["position"] / (2 * radius), "velocity": differences["velocity"] / speed,
                "angular_velocity": differences["angular_velocity"] * radius / speed}
    print(f"\nrolling {rolling}: {len(states)} states over {states[-1][0]} steps, largest relative differences "
          + ", ".join(f"{key} {value:.2e}" for key, value in relative.items()))
    slowed = states[0][2]["velocity"][0, 0] - states[-1][2]["velocity"][0, 0]
    assert slowed > 0.5 * 5.0 / 7.0 * 0.2 * 9.81 * ROLLING_STEPS * dt  # the resistance acted
    assert all(value <= CONTACT_RELATIVE_TOLERANCE for value in relative.values()), relative


def mesh_roll_case(speed=0.3, diameter=0.01, plate_end=0.02):
    """A sphere rolling without slip (at an angle to x) across the diagonal seam of a
    two-triangle plate and over its edge at x = ``plate_end``, under gravity."""
    radius = 0.5 * diameter
    sideways = 0.05  # m/s
    raw = {
        "simulation": {"name": "mesh_roll", "duration": 0.2, "gravity": [0.0, 0.0, -9.81],
                       "domain_min": [-0.05, -0.03, -0.1], "domain_max": [0.1, 0.03, 0.05]},
        "contact": {"history_rotation": "project"},
        "material": [{"name": "grain", "youngs_modulus": 5e7, "poisson_ratio": 0.3, "density": 2500.0},
                     {"name": "steel", "youngs_modulus": 2e8, "poisson_ratio": 0.25, "density": 7800.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.3},
                        {"materials": ["grain", "steel"], "restitution": 0.5, "friction": 0.3}],
        "particle_type": [{"name": "bead", "diameter": diameter, "material": "grain"}],
        "wall": [{"name": "plate", "material": "steel", "builder": "plate",
                  "builder_params": {"corners": [[-0.03, -0.02, 0.0], [plate_end, -0.02, 0.0],
                                                 [plate_end, 0.02, 0.0], [-0.03, 0.02, 0.0]]}}],
        "particles": [{"particle_type": "bead", "positions": [[-0.02, -0.005, radius]],
                       "velocities": [[speed, sideways, 0.0]],
                       "angular_velocities": [[-sideways / radius, speed / radius, 0.0]]}],
    }
    return parse_case(raw, source="<mesh roll>")


@needs_liggghts
def test_rolling_across_a_mesh_seam_and_over_its_edge_agrees_with_liggghts(tmp_path):
    base = mesh_roll_case()
    dt = build_scene(base).step.time_step
    case = with_overrides(base, output__snapshot_interval=COMPARE_EVERY * dt)
    mesh = case.mesh_walls[0]
    assert mesh.n_faces == 2
    differences, states = compare_trajectories(case, tmp_path / "deck", extra_columns=("fx", "fy", "fz"))
    scene = build_scene(case)
    radius = float(scene.type_radius[0])
    speed = float(np.linalg.norm(scene.initial_velocity[0]))
    weight = float(scene.type_mass[0] * 9.81)
    relative = {"position": differences["position"] / (2 * radius), "velocity": differences["velocity"] / speed,
                "angular_velocity": differences["angular_velocity"] * radius / speed,
                "force": differences["force"] / weight}
    print(f"\nmesh roll: {len(states)} states, largest relative differences "
          + ", ".join(f"{key} {value:.2e}" for key, value in relative.items()))
    # the path crossed the seam between the two triangles ...
    seam_start, seam_end = mesh.vertices[sorted(set(mesh.faces[0]) & set(mesh.faces[1]))]
    seam = seam_end - seam_start

    def side(point):
        offset = point - seam_start
        return np.sign(seam[0] * offset[1] - seam[1] * offset[0])
    assert side(states[0][1]["position"][0]) != side(states[-1][1]["position"][0])
    # ... rode the plate's edge (centre beyond it, still pushed by the mesh) and fell off
    plate_end = float(mesh.vertices[:, 0].max())
    edge_forces = [np.linalg.norm(ours["force"][0]) for _, ours, _ in states
                   if ours["position"][0, 0] > plate_end and ours["position"][0, 2] > 0.0]
    assert max(edge_forces) > 0.1 * weight
    assert states[-1][1]["position"][0, 2] < -radius
    assert all(value <= MESH_RELATIVE_TOLERANCE for value in relative.values()), relative


POUR_SEEDS = (1, 2, 3)
POUR_DENSITY_TOLERANCE = 0.01  # relative, mean over the seeds
POUR_COORDINATION_TOLERANCE = 0.03


def pour_case(seed):
    """400 beads of 8 mm poured into an open mesh box of 80 x 80 mm (soft, 10 MPa)."""
    raw = {
        "simulation": {"name": "pour", "duration": 0.8, "seed": seed, "gravity": [0.0, 0.0, -9.81],
                       "domain_min": [-0.05, -0.05, -0.01], "domain_max": [0.05, 0.05, 0.12],
                       "stop_when_settled": True},
        "output": {"snapshot_interval": 0.1},
        "contact": {"history_rotation": "project"},
        "material": [{"name": "grain", "youngs_modulus": 1e7, "poisson_ratio": 0.3, "density": 2500.0},
                     {"name": "wall", "youngs_modulus": 1e7, "poisson_ratio": 0.3, "density": 2500.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.3},
                        {"materials": ["grain", "wall"], "restitution": 0.5, "friction": 0.3}],
        "particle_type": [{"name": "bead", "diameter": 0.008, "material": "grain"}],
        "wall": [{"name": "box", "material": "wall", "builder": "box",
                  "builder_params": {"x_min": -0.04, "x_max": 0.04, "y_min": -0.04, "y_max": 0.04,
                                     "wall_heights": 0.11}}],
        "insertion": [{"particle_type": "bead", "region": {"box_min": [-0.039, -0.039, 0.06],
                                                            "box_max": [0.039, 0.039, 0.1]},
                       "rate": 4000.0, "count": 400, "velocity": [0.0, 0.0, -0.5]}],
    }
    return parse_case(raw, source=f"<pour seed {seed}>")


@needs_liggghts
def test_a_small_pour_gives_the_same_bed_as_liggghts(tmp_path):
    from tdem.analysis import analyze_run
    from tdem.run.simulation import Simulation

    beds = {"tdem": [], "liggghts": []}
    for seed in POUR_SEEDS:
        case = pour_case(seed)
        ours = Simulation(case).run(tmp_path / f"tdem_{seed}", progress=False)
        deck_dir = tmp_path / f"deck_{seed}"
        write_deck(case, deck_dir)
        run_liggghts(deck_dir)
        theirs = import_liggghts([deck_dir / "post" / "*.dump"], case, tmp_path / f"liggghts_{seed}")
        for code, run_dir in (("tdem", ours), ("liggghts", theirs)):
            analysis = analyze_run(run_dir, plots=False, write=False)
            with h5py.File(run_dir / "run.h5") as h5:
                status = h5["final"].attrs["status"]
            beds[code].append((analysis["n_particles"]["all"], analysis["packing_density"]["global"],
                               analysis["coordination"]["all"], status))
    print("\npour (particles, packing density, mean CN, status) per seed:")
    for code, rows in beds.items():
        print(f"  {code:9s}: " + "; ".join(f"{n} {phi:.4f} {cn:.3f} {status}" for n, phi, cn, status in rows))
    for code in beds:
        assert all(n == 400 and status == "settled" for n, _, _, status in beds[code])
    density = {code: np.mean([row[1] for row in rows]) for code, rows in beds.items()}
    coordination = {code: np.mean([row[2] for row in rows]) for code, rows in beds.items()}
    print(f"  means: packing density {density}, mean CN {coordination}")
    assert abs(density["tdem"] / density["liggghts"] - 1.0) < POUR_DENSITY_TOLERANCE
    assert abs(coordination["tdem"] / coordination["liggghts"] - 1.0) < POUR_COORDINATION_TOLERANCE


SAND_CASE = Path(__file__).resolve().parents[1] / "cases" / "examples" / "sand_periodic.toml"
SAND_SEEDS = (1, 2, 3)
# |difference of the codes' means| within this many standard errors of it (each code's seed
# spread over its seeds): tdem compare's rule for a change beyond the spread
SAND_STANDARD_ERRORS = 2.0


def sand_case(seed):
    """The guide's lognormal sand (median 5 mm, sigma 0.3, 3–9 mm) poured into an x–y periodic
    box, as LIGGGHTS runs it (its history rotation; 20 quantile sizes in the deck)."""
    return load_case(SAND_CASE, overrides={"simulation.seed": seed, "contact.history_rotation": "project"})


@needs_liggghts
def test_a_polydisperse_pour_into_a_periodic_box_packs_as_in_liggghts(tmp_path):
    """Three seeds each: the packing density and the mean CN of the two codes' beds (by the
    minimum image across the periodic sides) differ by less than their seed spreads allow."""
    from tdem.analysis import analyze_run
    from tdem.run.simulation import Simulation

    beds = {"tdem": [], "liggghts": []}
    for seed in SAND_SEEDS:
        case = sand_case(seed)
        ours = Simulation(case).run(tmp_path / f"tdem_{seed}", progress=False)
        deck_dir = tmp_path / f"deck_{seed}"
        deck = write_deck(case, deck_dir)[1]
        assert "boundary        p p f" in deck.text
        run_liggghts(deck_dir)
        theirs = import_liggghts([deck_dir / "post" / "*.dump"], case, tmp_path / f"liggghts_{seed}")
        for code, run_dir in (("tdem", ours), ("liggghts", theirs)):
            analysis = analyze_run(run_dir, plots=False, write=False)
            assert analysis["n_particles"]["all"] == 300
            beds[code].append((analysis["packing_density"]["global"], analysis["coordination"]["all"]))
    print("\nperiodic sand (packing density, mean CN) per seed:", beds)
    for column, name in ((0, "packing density"), (1, "mean CN")):
        values = {code: np.array([row[column] for row in rows]) for code, rows in beds.items()}
        error = math.sqrt(sum(v.var(ddof=1) / len(v) for v in values.values()))
        difference = values["tdem"].mean() - values["liggghts"].mean()
        print(f"  {name}: tdem {values['tdem'].mean():.4f}, LIGGGHTS {values['liggghts'].mean():.4f}, "
              f"difference {difference:+.4f}, its standard error {error:.4f}")
        assert abs(difference) < SAND_STANDARD_ERRORS * error


def crowded_opening_case(seed, shortfall):
    """20 mm spheres falling at 1 m/s out of the thesis' large-sphere opening (69 x 55 x 30 mm)
    at its 350 /s: a stream too dense to place every sphere as it falls due."""
    raw = {
        "simulation": {"name": "opening", "duration": 0.25, "seed": seed, "gravity": [0.0, 0.0, -9.81],
                       "domain_min": [-0.1, -0.1, -1.2], "domain_max": [0.2, 0.2, 0.2]},
        "output": {"snapshot_interval": 0.05},
        "material": [{"name": "grain", "youngs_modulus": 1e8, "poisson_ratio": 0.3, "density": 2700.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.5}],
        "particle_type": [{"name": "large", "diameter": 0.02, "material": "grain"}],
        "insertion": [{"particle_type": "large", "rate": 350.0, "count": 100, "velocity": [0.0, 0.0, -1.0],
                       "region": {"box_min": [0.0, 0.0, 0.1], "box_max": [0.06928, 0.055, 0.13]},
                       "shortfall": shortfall}],
    }
    return parse_case(raw)


# LIGGGHTS' stream and tdem's with its rule: mean counts over the seeds at each snapshot from
# 0.15 s on, relative (measured: 0 to 1.8 %; one sphere in 57 is 1.8 %)
SKIP_TOLERANCE = 0.025
# at least this much more delivered with tdem's rule from 0.15 s on (measured 7 %)
MAKE_UP_GAIN = 0.05


@needs_liggghts
def test_a_crowded_stream_skipping_like_liggghts_delivers_as_liggghts_does(tmp_path):
    """The shortfall rule against LIGGGHTS' fix insert/rate/region: with "skip" tdem's crowded
    stream has as many spheres in at every snapshot as LIGGGHTS' (three seeds); with "make_up"
    it has more, which is why its large spheres arrive sooner in the thesis' scenes."""
    from tdem.run.simulation import Simulation

    def in_scene(run_dir):
        with h5py.File(run_dir / "run.h5") as h5:
            snapshots = h5["snapshots"]
            return [len(snapshots[name]["type"]) for name in sorted(snapshots)]

    counts = {"make_up": [], "skip": [], "liggghts": []}
    for seed in POUR_SEEDS:
        for rule in ("make_up", "skip"):
            counts[rule].append(in_scene(Simulation(crowded_opening_case(seed, rule)).run(
                tmp_path / f"{rule}_{seed}", progress=False)))
        deck_dir = tmp_path / f"deck_{seed}"
        write_deck(crowded_opening_case(seed, "skip"), deck_dir)
        run_liggghts(deck_dir)
        counts["liggghts"].append(in_scene(import_liggghts([deck_dir / "post" / "*.dump"],
                                                           crowded_opening_case(seed, "skip"), tmp_path / f"l_{seed}")))
    n = min(len(rows) for rows in counts["skip"] + counts["liggghts"])
    mean = {code: np.mean([row[:n] for row in rows], axis=0) for code, rows in counts.items()}
    print("\nspheres in at each 0.05 s:", {code: values.tolist() for code, values in mean.items()})
    later = slice(3, n)  # from 0.15 s on
    assert np.all(mean["liggghts"][later] < 350.0 * 0.05 * np.arange(n)[later])  # crowded: behind the schedule
    assert np.all(np.abs(mean["skip"][later] / mean["liggghts"][later] - 1.0) <= SKIP_TOLERANCE)
    assert np.all(mean["make_up"][later] / mean["liggghts"][later] - 1.0 >= MAKE_UP_GAIN)


@needs_liggghts
def test_a_bed_settled_in_liggghts_starts_a_tdem_run_and_stays_at_rest(tmp_path):
    """The pour settled by LIGGGHTS, imported, and given to tdem as the start of a run
    (`tdem simulate --start-from`): its contact overlaps (a settled bed's, below 1 % of d) are
    taken, `tdem check` reports them, and the bed stays where it was."""
    import sys

    from tdem.case import initial_overlaps, resolved_toml
    from tdem.io.run_folder import case_from_final

    case = pour_case(1)
    deck_dir = tmp_path / "deck"
    write_deck(case, deck_dir)
    run_liggghts(deck_dir)
    imported = import_liggghts([deck_dir / "post" / "*.dump"], case, tmp_path / "imported")
    start = case_from_final(case, imported)
    positions = np.concatenate([np.asarray(block.positions) for block in start.particles])
    overlaps = initial_overlaps(positions, np.full(len(positions), 0.004), start.plane_walls, start.mesh_walls)
    assert len(positions) == 400 and len(overlaps) > 100  # a settled bed: contacts everywhere
    assert 0.0 < overlaps.ratio[0] < 0.01
    case_file = tmp_path / "pour.toml"
    case_file.write_text(resolved_toml(case))
    checked = subprocess.run([sys.executable, "-m", "tdem.cli", "check", str(case_file), "--set",
                              "simulation.max_initial_overlap_ratio=0.01"], capture_output=True, text=True)
    assert checked.returncode == 0, checked.stderr
    done = subprocess.run([sys.executable, "-m", "tdem.cli", "simulate", "--case", str(case_file), "--start-from",
                           str(imported), "--set", "simulation.duration=0.02", "--set",
                           "simulation.stop_when_settled=false", "--out", str(tmp_path / "continued"), "--no-analysis",
                           "--quiet", "--threads", "1"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    with h5py.File(tmp_path / "continued" / "run.h5", "r") as h5:
        final = h5["final"]
        assert final.attrs["status"] == "completed" and len(final["id"]) == 400
        moved = np.linalg.norm(final["position"][...][np.argsort(final["id"][...])] - positions, axis=1)
    # at rest as a settled bed is (tdem's settling criterion, which the LIGGGHTS deck applies):
    # nearly every sphere moved less than a hundredth of a diameter, none faster than the cap
    from tdem.scene.settling import SETTLED_FRACTION, SETTLED_MAX_SPEED

    assert np.mean(moved < 0.01 * 0.008) >= SETTLED_FRACTION
    assert moved.max() < SETTLED_MAX_SPEED * 0.02
    # deeper than the bound: refused with today's message, the key named
    tight = subprocess.run([sys.executable, "-m", "tdem.cli", "simulate", "--case", str(case_file), "--start-from",
                            str(imported), "--set", f"simulation.max_initial_overlap_ratio={overlaps.ratio[0] / 2}",
                            "--out", str(tmp_path / "refused")], capture_output=True, text=True)
    assert tight.returncode == 1 and "max_initial_overlap_ratio" in tight.stderr
    assert not (tmp_path / "refused").exists()


def test_without_liggghts_its_tests_are_skipped_with_the_reason_and_none_fails(tmp_path):
    """A newcomer's machine: the tests that need LIGGGHTS, run with no ``liggghts`` on the PATH,
    are all skipped with the reason (none fails, none errors)."""
    import sys

    bare_path = os.pathsep.join(folder for folder in os.environ.get("PATH", "").split(os.pathsep)
                                if folder and not (Path(folder) / "liggghts").exists())
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "-m", "liggghts",
                             "-o", "addopts=", str(Path(__file__))], capture_output=True, text=True,
                            env={**os.environ, "PATH": bare_path}, cwd=tmp_path, timeout=300)
    summary = result.stdout.strip().splitlines()[-1]
    needing = [line for line in Path(__file__).read_text().splitlines() if line == "@needs_liggghts"]
    assert result.returncode == 0, result.stdout[-3000:]
    assert "failed" not in summary and "error" not in summary and "passed" not in summary, summary
    skipped = int(summary.split(" skipped")[0].split()[-1])
    assert skipped >= len(needing) >= 6, summary  # parametrized ones count once per case
    assert result.stdout.count(NO_LIGGGHTS) >= 1
