"""``tdem check``: validate a case and print its time step, cost and compiled physics (no Taichi)."""
from __future__ import annotations

from tdem.cli.common import case_arguments, load_from_args


def add_command(commands):
    check = commands.add_parser("check", help="validate a case and print its time step and cost")
    case_arguments(check, positional=True)
    check.set_defaults(handler=run)


def run(args) -> int:
    from tdem.scene import build_scene, steps_for_duration

    case = load_from_args(args)
    scene = build_scene(case)
    step = scene.step
    print(f"case: {case.name} ({case.source})")
    counts = dict(zip(scene.type_names, scene.type_counts.astype(int).tolist()))
    print("particles: " + ", ".join(f"{name} {count}" for name, count in counts.items())
          + f" (total {sum(counts.values())})")
    for kind in case.particle_types:
        if not kind.sizes.is_fixed:
            print(f"sizes: {kind.name} {kind.sizes.kind} by {kind.sizes.by}, d {1e3 * kind.sizes.smallest:.4g}–"
                  f"{1e3 * kind.sizes.largest:.4g} mm (the time step and the skin from the smallest)")
    if scene.periodic_axes:
        print("periodic: " + ", ".join(f"{'xyz'[axis]} (period {scene.period[axis]:.4g} m)"
                                       for axis in scene.periodic_axes))
    for name, rayleigh in step.rayleigh_times.items():
        print(f"Rayleigh time T_R[{name}]: {rayleigh:.4g} s")
    law = "Hertz" if scene.slots.normal == "hertz" else "Hooke"
    print(f"{law} contact time at {step.max_impact_speed:.3g} m/s: {step.hertz_time_min:.4g} s ({step.hertz_pair})")
    mode = f"auto, {case.simulation['rayleigh_fraction']} T_R" if step.automatic else "given"
    print(f"time step: {step.time_step:.4g} s ({mode}); dt/T_R = {step.rayleigh_fraction:.3f}; "
          f"{step.steps_per_contact:.1f} steps per {law} contact")
    print("contact slots compiled: " + ", ".join(scene.slots.compiled)
          + (f"; cohesion reaches {scene.slots.reach:.4g} m beyond contact" if scene.slots.reach else ""))
    if scene.slots.cohesion == "electrostatic":
        print(f"warning: Coulomb's force is cut off {scene.slots.reach:.4g} m beyond contact "
              "([contact].cohesion_range): a truncated long-range force is an approximation "
              "(the charges beyond it are not felt); widen the range to check that it does not matter")
    n_steps = steps_for_duration(case.simulation["duration"], step.time_step)
    print(f"steps for duration {case.simulation['duration']} s: {n_steps} "
          f"({n_steps * max(sum(counts.values()), 1):.3g} particle-steps)")
    if case.simulation["stiffness_scale"] != 1.0:
        print(f"stiffness_scale: Young's moduli multiplied by {case.simulation['stiffness_scale']}")
    print(f"plane walls: {len(case.plane_walls)}; neighbour skin {scene.skin:.4g} m")
    if len(scene.initial_position):
        from tdem.case import initial_overlaps

        overlaps = initial_overlaps(scene.initial_position, scene.initial_radius, case.plane_walls, case.mesh_walls,
                                    (scene.domain_min, scene.domain_max, scene.periodic_axes))
        largest = (f"; the largest {overlaps.depth[0]:.3g} m, {100 * overlaps.ratio[0]:.3g} % of the smaller "
                   "diameter" if len(overlaps) else "")
        walls = int((overlaps.second < 0).sum())
        print(f"explicit particles overlapping: {len(overlaps) - walls} pairs, {walls} with walls{largest} "
              f"(taken up to [simulation].max_initial_overlap_ratio = {case.simulation['max_initial_overlap_ratio']:g})")
    if case.mesh_walls:
        print("mesh walls: " + ", ".join(f"{mesh.name} ({mesh.n_faces} triangles, {mesh.open_edges} open edges)"
                                         for mesh in case.mesh_walls))
    for wall in case.resolved["wall"]:
        from tdem.geometry.models import builder_wall_complexity_mm

        complexity = builder_wall_complexity_mm(wall.get("builder") or "", wall.get("builder_params"))
        if complexity is not None:
            print(f"disruptor complexity: {complexity:.1f} mm")
    for warning in step.warnings():
        print(f"warning: {warning}")
    return 0
