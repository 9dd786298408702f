"""Rate-based insertion: the count follows rate × time, nothing overlaps, the same seed gives
the same particles, and a crowded region either makes up its deficit (tdem's rule) or skips what
finds no room and runs longer (LIGGGHTS' rule)."""

import numpy as np
import pytest

from tdem.case import parse_case
from tdem.run.simulation import Simulation
from tolerances import ROUND_OFF

DIAMETER = 0.01


def insertion_scene(region, rate=1000.0, count=60, seed=1, gravity=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
                    walls=None, diameters=(DIAMETER,), shortfall="make_up"):
    raw = {
        "simulation": {"duration": 1.0, "gravity": list(gravity), "seed": seed,
                       "domain_min": [-0.2, -0.2, -0.2], "domain_max": [0.2, 0.2, 0.2]},
        "material": [{"name": "grain", "youngs_modulus": 1e8, "poisson_ratio": 0.3, "density": 2700.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.5}],
        "particle_type": [{"name": f"t{k}", "diameter": d, "material": "grain"} for k, d in enumerate(diameters)],
        "wall": walls or [],
        "insertion": [{"particle_type": f"t{k}", "region": region, "rate": rate, "count": count,
                       "velocity": list(velocity), "shortfall": shortfall} for k in range(len(diameters))],
    }
    return Simulation(parse_case(raw))


BOX = {"box_min": [-0.05, -0.05, 0.0], "box_max": [0.05, 0.05, 0.05]}
DISC = {"axis_point": [0.0, 0.0, 0.0], "radius": 0.05, "height": 0.03}


@pytest.mark.parametrize("region", [BOX, DISC], ids=["box", "cylinder"])
def test_the_inserted_count_follows_rate_times_time(region):
    sim = insertion_scene(region, rate=1000.0, count=60)
    for time in (0.0105, 0.0237, 0.0401, 0.07):
        sim.advance(round((time - sim.time) / sim.time_step))
        expected = min(60, int(1000.0 * sim.time))
        assert abs(sim.n_particles - expected) <= 1
    assert sim.n_particles == 60 and sim.inserter.finished and sim.inserter.deficit == 0
    # room for all: the stream delivered its stated rate (its last particle one time step late at most)
    assert sim.inserter.streams[0].delivered_rate() == pytest.approx(1000.0, rel=sim.time_step / 0.06, abs=0)


def test_inserted_particles_overlap_nothing_and_stay_inside_the_region():
    floor = {"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}
    # a second plane, cutting through the region: candidates behind it or within r of it are refused
    side = {"name": "side", "material": "grain", "plane": {"point": [0.03, 0, 0], "normal": [-1, 0, 0]}}
    plate = {"name": "plate", "material": "grain", "builder": "plate",
             "builder_params": {"corners": [[-0.1, 0.0, -0.1], [0.1, 0.0, -0.1], [0.1, 0.0, 0.1], [-0.1, 0.0, 0.1]]}}
    sim = insertion_scene(BOX, rate=5000.0, count=80, walls=[floor, side, plate], diameters=(0.01, 0.004))
    sim.advance(round(0.02 / sim.time_step))
    data = sim.particles(["position", "radius"])
    position, radius = data["position"], data["radius"]
    assert len(position) == 160
    gaps = np.linalg.norm(position[:, None] - position[None], axis=2) - (radius[:, None] + radius[None])
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() >= 0.0
    assert np.all(position[:, 2] >= radius)  # clear of the floor plane
    assert np.all(0.03 - position[:, 0] >= radius)  # clear of the side plane
    assert np.all(np.abs(position[:, 1]) >= radius)  # clear of the plate y = 0
    assert np.all((position >= np.array(BOX["box_min"])) & (position <= np.array(BOX["box_max"])))


def test_the_same_seed_inserts_the_same_particles():
    def positions(seed):
        sim = insertion_scene(BOX, count=30, seed=seed)
        sim.advance(round(0.035 / sim.time_step))
        data = sim.particles(["position", "particle_id"])
        return data["position"][np.argsort(data["particle_id"])]

    first, again, other = positions(7), positions(7), positions(8)
    assert np.array_equal(first, again)
    assert not np.allclose(first, other, rtol=0, atol=1e-3)


def test_a_crowded_region_reports_its_deficit():
    """A 25 mm cube holds only a few 10 mm spheres at rest: what does not fit is owed, reported
    in the log fields and carried over, never silently dropped."""
    sim = insertion_scene({"box_min": [0.0, 0.0, 0.0], "box_max": [0.025, 0.025, 0.025]}, rate=2000.0, count=40)
    sim.advance(round(0.03 / sim.time_step))
    stream = sim.inserter.streams[0]
    assert 1 <= sim.n_particles < 40
    assert stream.deficit > 0
    assert stream.inserted + stream.deficit == stream.owed(sim.time)
    assert not sim.inserter.finished


CROWDED_CUBE = {"box_min": [0.0, 0.0, 0.0], "box_max": [0.025, 0.025, 0.025]}  # a few 10 mm spheres at once


def pour_until_complete(shortfall):
    """A 2000 /s stream of 10 mm spheres falling out of the crowded 25 mm cube at 1 m/s: the
    stream's state at every step until its 40 particles are in (time s, inserted, deficit, skipped)."""
    sim = insertion_scene(CROWDED_CUBE, rate=2000.0, count=40, gravity=(0.0, 0.0, -9.81),
                          velocity=(0.0, 0.0, -1.0), shortfall=shortfall)
    stream, history = sim.inserter.streams[0], []
    while not sim.inserter.finished:
        sim.advance(1)
        history.append((sim.time, stream.inserted, stream.deficit, stream.skipped))
    return sim, history


def test_a_skipping_stream_leaves_out_what_finds_no_room_and_runs_longer():
    """LIGGGHTS' rule: every particle that falls due is placed or left out at once (nothing is
    owed), so the stream keeps its stated rate and ends (count + skipped) / rate after its start."""
    sim, history = pour_until_complete("skip")
    rate, stream = 2000.0, sim.inserter.streams[0]
    for time, inserted, deficit, skipped in history:
        assert deficit == 0
        assert inserted + skipped == int(np.floor(rate * time + 1e-9))
    assert stream.skipped > 0 and sim.n_particles == 40
    finished_at = history[-1][0]
    assert abs(finished_at - (40 + stream.skipped) / rate) <= sim.time_step
    assert stream.completed_at == finished_at and stream.delivered_rate() == 40 / finished_at < rate / 2


def test_making_up_a_deficit_delivers_a_crowded_stream_sooner_than_skipping():
    """tdem's rule on the same stream: nothing is left out, what was due and not placed is owed
    (inserted + deficit is what had fallen due at the last try), so the 40 particles are in before
    the skipping stream has them all."""
    made_up, history = pour_until_complete("make_up")
    for time, inserted, deficit, skipped in history:
        assert skipped == 0 and inserted + deficit <= min(40, int(np.floor(2000.0 * time + 1e-9)))
    assert max(deficit for _, _, deficit, _ in history) > 0  # the cube was crowded
    _, skipping = pour_until_complete("skip")
    assert history[-1][0] < skipping[-1][0]


def test_a_run_says_when_a_stream_fell_short_of_its_stated_rate(tmp_path, capsys):
    sim = insertion_scene(CROWDED_CUBE, rate=2000.0, count=40, gravity=(0.0, 0.0, -9.81), velocity=(0.0, 0.0, -1.0))
    sim.case.simulation["duration"] = 0.1
    sim.run(tmp_path / "run", progress=True)
    delivered = sim.inserter.streams[0].delivered_rate()
    assert f"delivered {delivered:.4g} /s of its stated 2000 /s" in capsys.readouterr().err


def test_a_shortfall_rule_it_does_not_know_is_refused_by_name():
    from tdem.case import CaseError

    with pytest.raises(CaseError, match=r"\[\[insertion\]\] #1\.shortfall: must be one of .make_up., .skip., got .later."):
        insertion_scene(BOX, shortfall="later")


def test_a_resumed_run_repeats_the_uninterrupted_one_bit_for_bit(tmp_path):
    """Two sizes poured into a mesh box on a plane floor: a run stopped after three snapshot
    intervals and resumed (particles, forces, every contact history, the insertion streams and
    their random state) ends exactly where the uninterrupted run ends."""
    from tdem.io.run_folder import read_log
    from tdem.run.simulation import read_snapshot, resume

    raw = {
        "simulation": {"duration": 0.1, "gravity": [0, 0, -9.81], "seed": 3,
                       "domain_min": [-0.1, -0.1, -0.05], "domain_max": [0.1, 0.1, 0.2]},
        "output": {"snapshot_interval": 0.02, "log_interval": 0.01},
        "material": [{"name": "grain", "youngs_modulus": 1e8, "poisson_ratio": 0.3, "density": 2700.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": 0.5}],
        "particle_type": [{"name": "a", "diameter": 0.01, "material": "grain"},
                          {"name": "b", "diameter": 0.006, "material": "grain"}],
        "wall": [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}},
                 {"name": "box", "material": "grain", "builder": "box",
                  "builder_params": {"x_min": -0.03, "x_max": 0.03, "y_min": -0.03, "y_max": 0.03,
                                     "wall_heights": 0.15}}],
        "insertion": [{"particle_type": "a", "region": {"box_min": [-0.02, -0.02, 0.0], "box_max": [0.02, 0.02, 0.03]},
                       "rate": 800.0, "count": 50},
                      {"particle_type": "b", "region": {"box_min": [-0.02, -0.02, 0.035], "box_max": [0.02, 0.02, 0.055]},
                       "rate": 1500.0, "count": 80}],
    }
    Simulation(parse_case(raw)).run(tmp_path / "whole", progress=False)
    time_step = Simulation(parse_case(raw)).time_step
    raw["simulation"]["duration"] = 3 * round(0.02 / time_step) * time_step  # stop at a snapshot
    Simulation(parse_case(raw)).run(tmp_path / "parts", progress=False)
    resume(tmp_path / "parts", {"simulation.duration": 0.1}, progress=False)
    whole, parts = read_snapshot(tmp_path / "whole"), read_snapshot(tmp_path / "parts")
    assert whole["step"] == parts["step"] and len(whole["id"]) > 100
    for name in ("id", "position", "velocity", "angular_velocity"):
        assert np.array_equal(whole[name], parts[name]), name
    springs = (np.count_nonzero(np.any(whole["contact_tangential_displacement"] != 0, axis=1))
               + np.count_nonzero(np.any(whole["wall_tangential_displacement"] != 0, axis=(1, 2)))
               + np.count_nonzero(np.any(whole["mesh_tangential_displacement"] != 0, axis=(1, 2))))
    assert springs > 10  # friction at work: histories were carried over
    # the resumed run's first log line reports the state it resumed as the whole run logged it there
    logs = {name: read_log(tmp_path / name) for name in ("whole", "parts")}
    stop_step = 3 * round(0.02 / time_step)
    resumed = [r for r in logs["parts"] if r.get("step") == stop_step][-1]
    uninterrupted = [r for r in logs["whole"] if r.get("step") == stop_step]
    assert len(uninterrupted) == 1 and resumed["max_overlap_ratio"] > 0
    for name in ("max_overlap_ratio", "particles", "slow_fraction", "max_speed"):
        assert resumed[name] == uninterrupted[0][name], name
    # a sum over the particles in memory order, which the resume's neighbour rebuild changes
    assert resumed["kinetic_energy"] == pytest.approx(uninterrupted[0]["kinetic_energy"], rel=ROUND_OFF, abs=0)
