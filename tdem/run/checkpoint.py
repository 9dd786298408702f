"""Checkpointing: a Simulation's state in the run.h5 snapshot layout with every contact history,
and the restore that continues from it bit for bit (particles, forces, histories, insertion
streams and their random state, the step count)."""
from __future__ import annotations

import json

import numpy as np


def snapshot_data(sim) -> dict:
    """The state in the run.h5 snapshot layout, sorted by particle id, with the contact
    histories (for resuming) as extra datasets."""
    data = sim.state.to_numpy()
    order = np.argsort(data["particle_id"], kind="stable")
    owner, neighbour, history = sim.neighbors.owned_pairs_numpy(sim.state.count)  # each pair once
    ids = data["particle_id"]
    in_contact = np.any(history != 0.0, axis=1)
    pair_ids = np.stack([ids[owner], ids[neighbour]], axis=1)[in_contact]
    wall_history = sim.state.wall_history.to_numpy()[: sim.state.count, : sim.scene.n_plane_walls]
    extra = {
        "contact_pair_id": pair_ids.astype(np.int64).reshape(-1, 2),
        **_history_datasets(sim, "contact", history[in_contact].reshape(-1, sim.slots.history_size)),
        **_history_datasets(sim, "wall", wall_history[order]),
        "force": data["force"][order],
        "torque": data["torque"][order],
        "overlap_ratio": sim.state.overlap_ratio.to_numpy()[: sim.state.count][order],  # for the log
    }
    if sim.triangles.n:
        extra["mesh_triangle"] = sim.state.mesh_triangle.to_numpy()[: sim.state.count][order]
        extra["mesh_contact_point"] = sim.state.mesh_point.to_numpy()[: sim.state.count][order]
        extra.update(_history_datasets(sim, "mesh",
                                       sim.state.mesh_history.to_numpy()[: sim.state.count][order]))
    return {
        "id": ids[order].astype(np.int64),
        "type": data["particle_type"][order].astype(np.int32),
        "radius": data["radius"][order],
        "position": data["position"][order],
        "velocity": data["velocity"][order],
        "angular_velocity": data["angular_velocity"][order],
        "extra": extra,
        "attrs": {"resume_state": json.dumps(resume_state(sim))},
    }


def _history_datasets(sim, prefix: str, history: np.ndarray) -> dict:
    """Contact histories as snapshot datasets, one per part of ``ContactSlots.history_parts``
    (``<prefix>_tangential_displacement``, m; with EPSD ``<prefix>_rolling_torque``, N·m; with
    capillary bridges ``<prefix>_liquid_bridge``, 1 formed or 0)."""
    return {f"{prefix}_{name}": history[..., first:end] for name, first, end in sim.slots.history_parts}


def _saved_history(sim, snapshot: dict, prefix: str):
    """The parts of :meth:`_history_datasets` joined again (None if the snapshot has none);
    a part the snapshot lacks (written without that slot) is zero."""
    first_name = f"{prefix}_{sim.slots.history_parts[0][0]}"
    if first_name not in snapshot:
        return None
    base = np.asarray(snapshot[first_name])
    parts = [np.asarray(snapshot[f"{prefix}_{name}"]) if f"{prefix}_{name}" in snapshot
             else np.zeros(base.shape[:-1] + (end - first,)) for name, first, end in sim.slots.history_parts]
    return np.concatenate(parts, axis=-1)


def restore(sim, snapshot: dict):
    """Continue from a snapshot of :meth:`snapshot_data` (as :func:`read_snapshot` gives it):
    particles, forces, every contact history, the insertion streams and their random
    state, the step count. Forces (and each particle's deepest overlap, which the log reports)
    are not recomputed (that would advance the springs)."""
    scene, state = sim.scene, sim.state
    ids = np.asarray(snapshot["id"], dtype=np.int64)
    types = np.asarray(snapshot["type"], dtype=np.int32)
    resume = json.loads(snapshot["resume_state"])
    state.count = 0
    radii = np.asarray(snapshot["radius"], dtype=np.float64)
    state.add(types, snapshot["position"], snapshot["velocity"], snapshot["angular_velocity"], radii,
              scene.particle_mass(types, radii))
    state.set_numpy("particle_id", ids)
    state.next_id = resume["next_id"]
    sim._rebuild(first=True)
    memory_ids = state.particle_id.to_numpy()[: state.count]
    saved_row = np.searchsorted(ids, memory_ids)  # snapshot row of each memory slot
    for name in ("force", "torque", "overlap_ratio"):
        if name in snapshot:  # a snapshot written before overlap_ratio was kept lacks it
            state.set_numpy(name, np.asarray(snapshot[name])[saved_row])
    for saved_all, target in ((_saved_history(sim, snapshot, "wall"), state.wall_history),
                              (snapshot.get("mesh_triangle"), state.mesh_triangle),
                              (snapshot.get("mesh_contact_point"), state.mesh_point),
                              (_saved_history(sim, snapshot, "mesh"), state.mesh_history)):
        if saved_all is not None and np.size(saved_all):
            values = target.to_numpy()
            saved = np.asarray(saved_all)[saved_row]
            values[: state.count, : saved.shape[1]] = saved
            target.from_numpy(values)
    # every slot of the new list: its row, the pair's owned position, whether the row owns it
    owner, position, owned = sim.neighbors.owned_positions(state.count)
    neighbour = sim.neighbors.pairs.index.to_numpy()[: len(owner)]
    low = np.minimum(memory_ids[owner], memory_ids[neighbour])
    high = np.maximum(memory_ids[owner], memory_ids[neighbour])
    pairs = np.asarray(snapshot["contact_pair_id"], dtype=np.int64).reshape(-1, 2)
    if len(pairs) and len(owner):
        key_bits = np.int64(1) << 32
        saved_keys = pairs[:, 0] * key_bits + pairs[:, 1]
        by_key = np.argsort(saved_keys)
        wanted = low * key_bits + high
        found = np.clip(np.searchsorted(saved_keys[by_key], wanted), 0, len(saved_keys) - 1)
        match = saved_keys[by_key][found] == wanted
        history = sim.neighbors.pairs.history.to_numpy()
        saved_history = _saved_history(sim, snapshot, "contact")[by_key][found]
        history[position[owned]] = np.where(match[owned, None], saved_history[owned], 0.0)
        sim.neighbors.pairs.history.from_numpy(history)
        sim.neighbors.pairs.live.fill(1)  # histories written: the next force pass clears what is apart
    for stream, saved in zip(sim.inserter.streams if sim.inserter else [], resume["streams"]):
        stream.inserted, stream.deficit, stream.skipped = saved["inserted"], saved["deficit"], saved.get("skipped", 0)
        stream.retry_after, stream.failed_attempts = saved["retry_after"], saved["failed_attempts"]
        stream.completed_at = saved.get("completed_at")
        stream.rng.bit_generator.state = saved["rng"]
        if stream.sizes is not None:
            stream.size_rng.bit_generator.state = saved["size_rng"]
            stream.radius = saved["radius"]
    sim.step_count = int(snapshot["step"])


def resume_state(sim) -> dict:
    """What a resume needs beyond the arrays: the next particle id, each insertion stream's
    counts and random state."""
    resume = {"next_id": int(sim.state.next_id), "streams": []}
    for stream in (sim.inserter.streams if sim.inserter else []):
        sizes = ({"size_rng": stream.size_rng.bit_generator.state, "radius": stream.radius}
                 if stream.sizes is not None else {})
        resume["streams"].append({**sizes, "inserted": stream.inserted, "deficit": stream.deficit,
                                  "skipped": stream.skipped,
                                  "retry_after": stream.retry_after,
                                  "completed_at": stream.completed_at,
                                  "failed_attempts": stream.failed_attempts,
                                  "rng": stream.rng.bit_generator.state})
    return resume


class KeptState:
    """A copy of a simulation's state kept on the device, for the last good state of a run that
    goes unstable: :meth:`keep` copies every field that :func:`snapshot_data` reads into twin
    fields in one launch (device to device, no host copy: about a millisecond at 10 000
    spheres, where a host snapshot takes tens; the neighbour list only when it was rebuilt
    since, the mesh contacts only with a mesh), and :meth:`snapshot_data` gives the snapshot of
    the kept state, as :func:`snapshot_data` gave it then."""

    def __init__(self):
        self.places: tuple[str, ...] = ()
        self.twins = None
        self.count = self.resume = None
        self.rebuilds = None  # the neighbour list's rebuild count when its twins were written

    # the particle fields that snapshot_data writes out (the others it reads but drops)
    PARTICLE_FIELDS = ("position", "velocity", "angular_velocity", "force", "torque", "radius", "particle_type",
                       "particle_id", "overlap_ratio", "wall_history")
    MESH_FIELDS = ("mesh_triangle", "mesh_point", "mesh_history")  # with a mesh only
    # what changes only when the neighbour list is rebuilt
    LIST_PLACES = ("neighbors.start", "neighbors.lower", "rows.owned_start", "pairs.index")

    @classmethod
    def _fields(cls, sim) -> dict:
        """Every field that snapshot_data writes out, by a name of its place."""
        neighbors = sim.neighbors
        names = cls.PARTICLE_FIELDS + (cls.MESH_FIELDS if sim.triangles.n else ())
        fields = {f"state.{name}": getattr(sim.state, name) for name in names}
        fields.update({"neighbors.start": neighbors.start, "neighbors.lower": neighbors.lower,
                       "rows.owned_start": neighbors.rows.owned_start, "pairs.index": neighbors.pairs.index,
                       "pairs.history": neighbors.pairs.history})
        return fields

    def keep(self, sim):
        from tdem.engine.state import twins_of

        fields = self._fields(sim)
        count, neighbors = sim.state.count, sim.neighbors
        entries = int(neighbors.start[count])  # the list's entries, and the pairs' owned histories
        owned = int(neighbors.rows.owned_start[count])
        used = {"neighbors.start": count + 1, "rows.owned_start": count + 1, "pairs.index": entries,
                "pairs.history": owned}
        group = {"pairs.index": 1, "pairs.history": 2}  # else 0: a row a particle
        twins = twins_of(sim.engine, tuple(fields.values()),  # another set when the pairs have grown
                         tuple(group.get(place, 0) for place in fields))
        list_kept = twins is self.twins and self.rebuilds == neighbors.rebuilds
        rows = [0 if list_kept and place in self.LIST_PLACES else used.get(place, count) for place in fields]
        columns = [sim.scene.n_plane_walls if place == "state.wall_history" else
                   (field.shape[1] if len(field.shape) > 1 else 1) for place, field in fields.items()]
        twins.copy(rows, columns)
        self.places, self.twins, self.rebuilds = tuple(fields), twins, neighbors.rebuilds
        self.count, self.resume = count, json.dumps(resume_state(sim))

    def snapshot_data(self, sim) -> dict:
        """The snapshot of the kept state (the simulation's own fields are put back after)."""
        state, neighbors, pairs = sim.state, sim.neighbors, sim.neighbors.pairs
        live_fields, live_rows, live_count = self._fields(sim), neighbors.rows, state.count
        holders = {"state": state, "neighbors": neighbors, "pairs": pairs}
        try:
            for place, twin in zip(self.places, self.twins.twins):
                holder, name = place.split(".")
                if holder == "rows":
                    neighbors.rows = neighbors.rows._replace(**{name: twin})
                else:
                    setattr(holders[holder], name, twin)
            state.count = self.count
            data = snapshot_data(sim)
        finally:
            for place, field in live_fields.items():
                holder, name = place.split(".")
                if holder != "rows":
                    setattr(holders[holder], name, field)
            neighbors.rows, state.count = live_rows, live_count
        data["attrs"]["resume_state"] = self.resume
        return data
