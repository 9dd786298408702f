"""Periodic sides and size distributions (issue 42) in the renderer and in the LIGGGHTS import.

- The renderer: a sphere reaching across a periodic face is drawn up to the face and, as its
  periodic image, beyond the opposite face (the list of drawn spheres and the picture itself,
  in-memory frames and ``tdem render`` alike); nothing sticks out of the periodic box; a scene
  without periodic sides draws exactly its particles. A type of many sizes is labelled with its
  range of diameters and can be coloured by diameter; CN counts contacts across a periodic face.
- The import: dumps of a periodic, polydisperse LIGGGHTS bed (``boundary p p f``, image flags,
  a position a little beyond a periodic face, radii anywhere in the type's range) import with
  their radii, positions wrapped into the domain, and the overlap diagnostic seeing a contact
  through the periodic face, which a case without periodic sides does not see.
"""
import json

import numpy as np
import pytest

from tdem.io.packing import PeriodicBox
from tdem.render.colors import TYPE_PALETTE, coordination_numbers, map_values, particle_colours
from tdem.render.frames import FrameRenderer, drawn_spheres
from tdem.render.raster import ShadingStyle
from tdem.render.scene import ParticleFrame, RunScene, TypeTable
from tolerances import COORDINATE_ROUND_OFF_M

#: Unlit shading: every covered pixel shows its base colour exactly (no light, AO or fog).
FLAT = ShadingStyle(ambient=1.0, diffuse=0.0, specular=0.0, fog_strength=0.0, ao_strength=0.0)
WHITE = np.array(FLAT.background) * 255.0
# The scene: a box periodic along x (and, where said, y), spheres of radius RADIUS (m).
LOW, HIGH = np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.08, 0.1])
RADIUS = 0.008
STRADDLER = [0.003, 0.04, 0.01]  # reaches RADIUS − 0.003 m across the low x face
CORNER = [0.004, 0.077, 0.01]    # across the low x and the high y face
MIDDLE = [0.05, 0.04, 0.01]      # within no radius of any face
PERIOD = HIGH - LOW


def _frame():
    return ParticleFrame.from_data({"position": np.array([STRADDLER, CORNER, MIDDLE]), "radius": np.full(3, RADIUS),
                                    "type": np.array([1, 0, 0])})


def _drawn(spheres):
    """{(particle, rounded centre)} of drawn spheres."""
    return {(int(k), tuple(np.round(c, 12))) for k, c in zip(spheres.particle, spheres.centre)}


def test_drawn_spheres_hold_the_periodic_images_of_the_spheres_across_a_face():
    frame = _frame()
    plain = drawn_spheres(frame)
    assert np.array_equal(plain.centre, frame.position) and np.array_equal(plain.radius, frame.radius)
    assert np.array_equal(plain.particle, np.arange(frame.count))     # no periodic sides: the particles

    along_x = drawn_spheres(frame, PeriodicBox(LOW, HIGH, (0,)))
    shift_x, shift_y = np.array([PERIOD[0], 0, 0]), np.array([0, PERIOD[1], 0])
    expected = {(k, tuple(np.round(p, 12))) for k, p in enumerate(frame.position)}
    expected |= {(0, tuple(np.round(STRADDLER + shift_x, 12))), (1, tuple(np.round(CORNER + shift_x, 12)))}
    assert _drawn(along_x) == expected
    assert np.array_equal(along_x.radius, np.full(5, RADIUS))

    # near an edge of two periodic axes: an image across each face and one across the edge
    along_x_y = drawn_spheres(frame, PeriodicBox(LOW, HIGH, (0, 1)))
    corner_images = {tuple(np.round(CORNER + shift, 12)) for shift in (shift_x, -shift_y, shift_x - shift_y)}
    assert {centre for k, centre in _drawn(along_x_y) if k == 1} == {tuple(CORNER)} | corner_images
    assert np.count_nonzero(along_x_y.particle == 2) == 1               # the middle one: no image


def _pixel(renderer, image, point):
    column, row = np.floor(renderer.camera.project(np.asarray(point, float))[0]).astype(int)
    return image[row, column]


def test_a_sphere_across_a_periodic_face_is_drawn_at_both_sides_and_nothing_sticks_out():
    """From above: the straddling sphere shows inside the low x face, its image inside the high
    x face (in the sphere's type colour), and nothing beyond the low face; without periodic
    sides the sphere shows beyond the face and nothing by the high face."""
    frame = _frame()
    margin = np.array([0.02, 0.02, 0.0])
    inside, beyond, by_high_face = ([STRADDLER[0] + 0.003, 0.04, 0.01], [LOW[0] - 0.003, 0.04, 0.01],
                                    [HIGH[0] - 0.003, 0.04, 0.01])
    colour = np.rint(TYPE_PALETTE[1] * 255.0)
    images = {}
    for name, periodic in (("periodic", PeriodicBox(LOW, HIGH, (0,))), ("plain", None)):
        renderer = FrameRenderer([], view="top", size=(300, 240), types=TypeTable(("a", "b"), (2 * RADIUS,) * 2),
                                 particle_bounds=(LOW - margin, HIGH + margin), overlays=False, style=FLAT,
                                 periodic=periodic)
        images[name] = (renderer, renderer.render(frame))
    renderer, image = images["periodic"]
    assert np.allclose(_pixel(renderer, image, inside), colour, rtol=0, atol=1)
    assert np.allclose(_pixel(renderer, image, by_high_face), colour, rtol=0, atol=1)
    assert np.allclose(_pixel(renderer, image, beyond), WHITE, rtol=0, atol=1)
    renderer, image = images["plain"]
    assert np.allclose(_pixel(renderer, image, inside), colour, rtol=0, atol=1)
    assert np.allclose(_pixel(renderer, image, beyond), colour, rtol=0, atol=1)
    assert np.allclose(_pixel(renderer, image, by_high_face), WHITE, rtol=0, atol=1)


def _case_text(periodic, diameter="0.016"):
    return ("[simulation]\n" f"periodic = {json.dumps(periodic)}\n"
            f"domain_min = {LOW.tolist()}\ndomain_max = {HIGH.tolist()}\n"
            f"[[particle_type]]\nname = \"a\"\ndiameter = {diameter}\n"
            f"[[particle_type]]\nname = \"b\"\ndiameter = {diameter}\n")


def _write_run(run_dir, case_text, frame, largest=2 * RADIUS):
    from tdem.io.run_folder import RunWriter

    writer = RunWriter(run_dir, "periodic_render", case_text, ["a", "b"], [largest] * 2, [2500.0] * 2)
    snapshot = {"id": np.arange(frame.count, dtype=np.int64), "type": frame.type.astype(np.int32),
                "radius": frame.radius, "position": frame.position, "velocity": np.zeros((frame.count, 3)),
                "angular_velocity": np.zeros((frame.count, 3))}
    writer.snapshot(0.0, 0, snapshot)
    writer.final(0.0, 0, snapshot, {"status": "settled"})
    writer.close()


def test_tdem_render_of_a_periodic_run_draws_the_images(tmp_path):
    import imageio.v2 as imageio

    from tdem.cli import build_parser

    run_dir = tmp_path / "run"
    _write_run(run_dir, _case_text(["x"]), _frame())
    run = RunScene.open(run_dir)
    assert run.periodic.axes == (0,) and np.array_equal(run.periodic.lo, LOW) and np.array_equal(run.periodic.hi, HIGH)
    bounds, _ = run.survey()
    assert bounds[0][0] == LOW[0] and bounds[1][0] == PERIOD[0]        # framed on the box along x
    args = build_parser().parse_args(["render", str(run_dir), "--view", "top", "--size", "200x160", "--quiet"])
    assert args.handler(args) == 0
    image = imageio.imread(run_dir / "frames" / "top" / "000000.png")
    camera = FrameRenderer(run.walls, view="top", size=(200, 160), particle_bounds=bounds, overlays=False)
    by_high_face, beyond = [HIGH[0] - 0.003, 0.04, 0.01], [LOW[0] - 0.003, 0.04, 0.01]
    assert np.abs(_pixel(camera, image, by_high_face) - WHITE).sum() > 100    # the image, shaded
    assert np.allclose(_pixel(camera, image, beyond), WHITE, rtol=0, atol=1)  # nothing sticks out


def test_a_type_of_many_sizes_is_labelled_with_its_range_and_coloured_by_diameter(tmp_path):
    from tdem.cli import build_parser
    from tdem.render.video import value_range_for

    sizes = '{ distribution = "uniform", min = 0.004, max = 0.016 }'
    frame = ParticleFrame.from_data({"position": np.array([[0.02, 0.04, 0.01], [0.05, 0.04, 0.01], [0.08, 0.04, 0.01]]),
                                     "radius": np.array([0.002, 0.005, 0.008]), "type": np.zeros(3, dtype=np.int32)})
    run_dir = tmp_path / "run"
    _write_run(run_dir, _case_text([], sizes), frame)
    run = RunScene.open(run_dir)
    assert run.periodic is None
    assert run.types.sizes(0) == (0.004, 0.016) and run.types.diameter_range() == (0.004, 0.016)
    colours, legend = particle_colours(frame, "type", run.types)
    assert legend.entries[0][0] == "a (d = 4–16 mm)"
    assert np.array_equal(colours, np.tile(TYPE_PALETTE[0].astype(np.float32), (3, 1)))  # one type, one colour
    value_range = value_range_for(run, "diameter", None, 0.0)
    assert value_range == (0.004, 0.016)                               # the whole run's sizes
    colours, legend = particle_colours(frame, "diameter", run.types, value_range)
    assert np.array_equal(colours, map_values(2.0 * frame.radius, 0.004, 0.016).astype(np.float32))
    assert (legend.title, legend.unit, legend.low, legend.high) == ("diameter", "m", 0.004, 0.016)
    args = build_parser().parse_args(["render", str(run_dir), "--view", "side", "--size", "120x80",
                                      "--color-by", "diameter", "--quiet"])
    assert args.handler(args) == 0 and (run_dir / "frames" / "side" / "000000.png").is_file()


def test_coordination_numbers_count_a_contact_through_a_periodic_face():
    position = np.array([[0.001, 0.04, 0.01], [HIGH[0] - 0.001, 0.04, 0.01]])  # 2 mm apart through x
    radius = np.full(2, 0.001)
    assert coordination_numbers(position, radius, periodic=PeriodicBox(LOW, HIGH, (0,))).tolist() == [1, 1]
    assert coordination_numbers(position, radius).tolist() == [0, 0]


# ------------------------------------------------------------------------------------------
# the import of a periodic, polydisperse LIGGGHTS bed
# ------------------------------------------------------------------------------------------
BED_HIGH = [0.05, 0.05, 0.1]  # m: the bed's domain from the origin, periodic along x and y
SMALL, LARGE = 0.004, 0.006   # m: the type's two diameters (a discrete distribution)
# Atoms: 1 and 2 touch through the low/high x face (0.0019 + 0.05 − 0.047 = 0.0049 m apart, radii
# summing to 0.005 m: an overlap of 1e-4 m, 2.5 % of the smaller diameter); 3 (a radius between
# the two sizes) lies 2e-4 m beyond the high x face, as LIGGGHTS leaves it between neighbour-list
# rebuilds; image flags as LIGGGHTS counts them.
ATOMS = {"id": [1, 2, 3], "type": [1, 1, 1], "radius": [0.002, 0.003, 0.0025],
         "x": [0.0019, 0.047, 0.0502], "y": [0.02, 0.02, 0.04], "z": [0.01, 0.01, 0.01],
         "vx": [0.0] * 3, "vy": [0.0] * 3, "vz": [0.0] * 3, "omegax": [0.0] * 3, "omegay": [0.0] * 3,
         "omegaz": [0.0] * 3, "ix": [0, -1, 0], "iy": [0, 0, 0], "iz": [0, 0, 0]}
OVERLAP_RATIO = 1e-4 / (2 * 0.002)
# Relative: the overlap (1e-4 m) is a difference of lengths of ~5e-3 m, each rounded to ~1e-18 m.
OVERLAP_ROUND_OFF = 1e-12
WRAPPED_X = 0.0502 - 0.05


def _bed_case(periodic):
    from tdem.case import parse_case

    return parse_case({
        "simulation": {"name": "periodic_bed", "duration": 0.01, "domain_min": [0.0, 0.0, 0.0], "domain_max": BED_HIGH,
                       "periodic": periodic},
        "material": [{"name": "glass", "youngs_modulus": 5e7, "poisson_ratio": 0.3, "density": 2500.0}],
        "interaction": [{"materials": ["glass", "glass"], "restitution": 0.5, "friction": 0.4}],
        "particle_type": [{"name": "grain", "material": "glass", "diameter": {
            "distribution": "discrete", "diameters": [SMALL, LARGE], "fractions": [0.5, 0.5]}}],
        "particles": [{"particle_type": "grain",
                       "positions": [[0.01, 0.01, 0.01], [0.02, 0.01, 0.01], [0.03, 0.01, 0.01]],
                       "diameters": [SMALL, LARGE, SMALL]}],
    }, source="<periodic bed>")


def _write_dump(path, box_flags="pp pp ff", box_x=(0.0, 0.05)):
    """One frame of ATOMS as LIGGGHTS' dump custom writes it."""
    lines = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", "3", f"ITEM: BOX BOUNDS {box_flags}",
             f"{box_x[0]!r} {box_x[1]!r}", f"0.0 {BED_HIGH[1]!r}", f"0.0 {BED_HIGH[2]!r}",
             "ITEM: ATOMS " + " ".join(ATOMS)]
    lines += [" ".join(repr(values[k]) for values in ATOMS.values()) for k in range(3)]
    path.write_text("\n".join(lines) + "\n")


def _overlap_ratios(run_dir):
    lines = (run_dir / "log.jsonl").read_text().splitlines()
    return [json.loads(line)["max_overlap_ratio"] for line in lines if "max_overlap_ratio" in line]


def test_import_of_a_periodic_polydisperse_bed_wraps_positions_and_sees_contacts_through_the_face(tmp_path):
    import h5py

    from tdem.io.liggghts_import import import_liggghts

    _write_dump(tmp_path / "bed.dump")
    run_dir = import_liggghts([tmp_path / "bed.dump"], _bed_case(["x", "y"]), tmp_path / "run")
    with h5py.File(run_dir / "run.h5") as h5:
        radius, position = h5["final/radius"][()], h5["final/position"][()]
    assert np.array_equal(radius, ATOMS["radius"])                        # each its own size
    assert np.array_equal(position[:2], np.stack([ATOMS[a][:2] for a in "xyz"], axis=1))  # in the box: as dumped
    assert position[2, 0] == pytest.approx(WRAPPED_X, abs=COORDINATE_ROUND_OFF_M)           # wrapped into it
    assert position[2, 1:].tolist() == [ATOMS["y"][2], ATOMS["z"][2]]
    assert _overlap_ratios(run_dir) == [pytest.approx(OVERLAP_RATIO, rel=OVERLAP_ROUND_OFF, abs=0)]
    assert RunScene.open(run_dir).periodic.axes == (0, 1)                  # and the renderer knows it

    # the control: the same dump of a case without periodic sides sees no contact, wraps nothing
    _write_dump(tmp_path / "walled.dump", box_flags="ff ff ff")
    control = import_liggghts([tmp_path / "walled.dump"], _bed_case([]), tmp_path / "control")
    with h5py.File(control / "run.h5") as h5:
        assert h5["final/position"][()][2, 0] == ATOMS["x"][2]
    assert _overlap_ratios(control) == [0.0]


def test_import_refuses_a_dump_whose_periodic_box_is_not_the_cases_domain(tmp_path):
    from tdem.io.liggghts_import import LiggghtsImportError, import_liggghts

    _write_dump(tmp_path / "wide.dump", box_x=(0.0, 0.06))
    with pytest.raises(LiggghtsImportError, match=r"box along periodic x is \[0.0, 0.06\] m.*\[0.0, 0.05\] m"):
        import_liggghts([tmp_path / "wide.dump"], _bed_case(["x", "y"]), tmp_path / "run")
