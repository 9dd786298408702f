"""An engine: every field a scene needs, sized by a :class:`tdem.engine.pool.Capacity`, and the
kernels compiled for them (see :mod:`tdem.engine.pool` for why and how engines are shared)."""
from tdem.backend.taichi_api import ti
from tdem.engine.forces import MESH_CONTACTS_PER_PARTICLE, N_FLAGS, force_functions
from tdem.engine.integrate import StepKernels, Tables
from tdem.engine.neighbor_kernels import NeighborKernels
from tdem.engine.neighbors import INITIAL_PAIRS_PER_PARTICLE, PairList, row_fields
from tdem.engine.scene_data import SCENE_INT, SCENE_REAL, SceneScalars
from tdem.engine.state import StateKernels, particle_fields
from tdem.engine.views import new_field
from tdem.engine.walls import plane_fields, triangle_fields

# Room in the triangle candidate list per particle at first (it grows when needed).
INITIAL_TRIANGLES_PER_PARTICLE = 4


@ti.data_oriented
class Engine:
    """Fields for scenes within ``capacity`` of the physics ``key``
    (:func:`tdem.engine.forces.compile_key`), and their kernels: ``state_kernels``,
    ``neighbor_kernels``, ``step_kernels``."""

    def __init__(self, key: tuple, capacity):
        self.key = key
        self.capacity = capacity
        self.forces = force_functions(key)
        self.history_size = self.forces.history_size
        has_mesh = key[-1]
        particles = capacity.particles
        mesh_contacts = MESH_CONTACTS_PER_PARTICLE if has_mesh else 1
        self.state = particle_fields(particles, capacity.planes, mesh_contacts, self.history_size)
        self.scratch = particle_fields(particles, capacity.planes, mesh_contacts, self.history_size)
        self.rows = row_fields(particles, capacity.cells, capacity.cell_triangle_entries)
        self.pairs = PairList(INITIAL_PAIRS_PER_PARTICLE * particles, history_size=self.history_size)
        self.old_pairs = PairList(self.pairs.size, force_buffers=False, history_size=self.history_size)
        self.triangle_index = new_field(ti.i32, INITIAL_TRIANGLES_PER_PARTICLE * particles)
        self.triangles = triangle_fields(capacity.triangles)
        self.planes = plane_fields(capacity.planes)
        names = len(self.forces.names)
        self.tables = Tables(new_field(ti.f64, (capacity.particle_kinds, capacity.particle_kinds), names),
                             new_field(ti.f64, (capacity.wall_kinds, capacity.particle_kinds), names))
        self.scene_real = new_field(ti.f64, SCENE_REAL.size)
        self.scene_int = new_field(ti.i32, SCENE_INT.size)
        self.scalars = SceneScalars((self.scene_real, self.scene_int))
        self.flags = new_field(ti.i32, N_FLAGS)
        self.state_kernels = StateKernels(self)
        self.neighbor_kernels = NeighborKernels(self)
        self.step_kernels = StepKernels(self)
