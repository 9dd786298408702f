"""What went wrong and what to change: the diagnoses of a leak and of an unstable state."""
from __future__ import annotations

import math

import numpy as np

from tdem.scene.insertion import closest_points_on_triangles_grid

# A leaked particle that moved more than this fraction of its radius per step may have jumped a
# wall between two steps (the diagnosis then blames the step).
TUNNELLING_TRAVEL_RATIO = 0.5


def describe_leak(sim) -> str:
    """Where the latest leaked particle went and the likely cause."""
    scene = sim.scene
    behind = np.nonzero(sim.behind_plane_walls())[0]
    if len(behind):
        data = sim.particles(["position", "velocity", "particle_id"])
        index = int(behind[0])
        position = data["position"][index]
        wall = scene.wall_names[int(np.argmin(sim.scene.plane_distances(position[None])[0]))]
        where = (f"particle id {int(data['particle_id'][index])} lies behind plane wall {wall!r} at "
                 f"{np.array2string(position, precision=4)} m")
        speed = float(np.linalg.norm(data["velocity"][index]))
        radius = float(sim.state.radius.to_numpy()[index])
    else:
        record = sim.removed[-1]
        position, velocity = np.asarray(record["position"]), np.asarray(record["velocity"])
        low, high = np.asarray(scene.domain_min), np.asarray(scene.domain_max)
        faces = [f"{'xyz'[axis]} {'min' if position[axis] < low[axis] else 'max'}" for axis in range(3)
                 if position[axis] < low[axis] or position[axis] > high[axis]]
        where = (f"particle id {record['id']} left the domain through its {' and '.join(faces) or 'edge'} "
                 f"face at {np.array2string(position, precision=4)} m, t = {record['time']:.6g} s")
        speed = float(np.linalg.norm(velocity))
        radius = float(scene.type_radius.min())
    travel = speed * sim.time_step
    cause = (f"moving {speed:.3g} m/s it travels {travel:.3g} m per step, {100 * travel / radius:.3g} % of "
             "its radius; ")
    if travel > TUNNELLING_TRAVEL_RATIO * radius:
        cause += "fast enough to pass through a wall between two steps: lower the time step"
    else:
        cause += ("too slow to jump a wall, so either a wall let it through (too soft for the impact: "
                  "raise the stiffness; or a gap in the geometry) or the domain ends where a particle "
                  "may go (enlarge simulation.domain_min / domain_max)")
    return f"{where}; {cause}"


def deepest_contact(sim, index: int) -> str:
    """What particle ``index`` (memory order) overlaps most: another particle, a plane wall
    or a mesh wall, with the overlap (m)."""
    scene, count = sim.scene, sim.state.count
    position = sim.state.position.to_numpy()[:count]
    radius = sim.state.radius.to_numpy()[:count]
    ids = sim.state.particle_id.to_numpy()[:count]
    centre, own = position[index], radius[index]
    candidates = []
    gap = np.linalg.norm(position - centre, axis=1) - radius - own
    gap[index] = np.inf
    other = int(np.argmin(gap))
    if np.isfinite(gap[other]):
        candidates.append((-gap[other], f"particle id {int(ids[other])}"))
    for distance, name in zip(sim.scene.plane_distances(centre[None])[0], scene.wall_names):
        candidates.append((own - float(distance), f"plane wall {name!r}"))
    for mesh in sim.case.mesh_walls:
        closest = closest_points_on_triangles_grid(centre[None], mesh.vertices[mesh.faces])[0]
        candidates.append((own - float(np.linalg.norm(closest - centre, axis=1).min()), f"mesh wall {mesh.name!r}"))
    overlap, partner = max(candidates) if candidates else (0.0, "nothing")
    return f"{partner} (overlap {overlap:.3g} m)"


def instability(sim, record, speed_limit: float) -> str | None:
    """A diagnosis when the state has gone wrong — a non-finite value, an overlap beyond
    ``simulation.max_overlap_ratio`` of a diameter, or a speed beyond
    ``simulation.max_speed_ratio`` times the fastest the scene allows — naming the particle,
    its contact and what to change; None when the state is sound."""
    limit = sim.case.simulation["max_overlap_ratio"]
    finite = math.isfinite(record["kinetic_energy"]) and math.isfinite(record["max_overlap_ratio"])
    if finite and record["max_overlap_ratio"] <= limit and record["max_speed"] <= speed_limit:
        return None
    data = sim.particles(["position", "velocity", "overlap_ratio", "particle_id", "particle_type"])
    speed = np.linalg.norm(data["velocity"], axis=1)
    if finite and record["max_overlap_ratio"] > limit:
        culprit = int(np.argmax(data["overlap_ratio"]))
        what = (f"an overlap of {100 * data['overlap_ratio'][culprit]:.3g} % of a diameter (limit "
                f"simulation.max_overlap_ratio = {limit:g}) with {sim.deepest_contact(culprit)}")
    elif finite:
        culprit = int(np.argmax(speed))
        what = (f"a speed of {speed[culprit]:.3g} m/s, more than simulation.max_speed_ratio = "
                f"{sim.case.simulation['max_speed_ratio']:g} times the fastest that gravity, the "
                f"initial and inserted speeds{' and the ' + sim.slots.cohesion.replace('_', ' ') + ' forces' if sim.slots.cohesion != 'none' else ''}"
                f" allow ({speed_limit / sim.case.simulation['max_speed_ratio']:.3g}"
                " m/s): energy is being created")
    else:
        broken = ~np.all(np.isfinite(np.concatenate([data["position"], data["velocity"]], axis=1)), axis=1)
        culprit = int(np.argmax(broken | ~np.isfinite(data["overlap_ratio"])))
        what = f"non-finite positions or velocities ({int(broken.sum())} particles)"
    step = sim.scene.step
    timing = (f"the step is {sim.time_step:.3g} s = {step.rayleigh_fraction:.3g} T_R and an impact at "
              f"{step.max_impact_speed:.3g} m/s lasts {step.steps_per_contact:.1f} steps")
    if step.warnings():
        cause = f"likely cause: {timing}, too few; lower simulation.rayleigh_fraction (or time_step)"
    else:
        cause = (f"{timing}, enough, so the likely cause is particles too soft for their load or speed: "
                 "raise the Young's moduli or simulation.stiffness_scale")
    return (f"numerical instability at t = {sim.time:.6g} s: {what}, first at particle id "
            f"{int(data['particle_id'][culprit])} ({sim.scene.type_names[data['particle_type'][culprit]]}) "
            f"at {np.array2string(data['position'][culprit], precision=4)} m moving "
            f"{float(np.linalg.norm(data['velocity'][culprit])):.3g} m/s; {cause}. The last good state "
            "is in /final; `tdem simulate --resume RUN_DIR --set KEY=VALUE` goes on from the last "
            "complete snapshot with changed settings.")
