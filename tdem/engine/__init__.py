"""The engine: particle state, neighbour list, walls, the force pass and the integrator.

An :class:`~tdem.engine.engine.Engine` holds every field a scene needs, sized for a class of
scenes, and the kernels compiled for them; scenes of the same physics share engines
(:mod:`tdem.engine.pool`) and reach the kernels as data — scene scalars, walls, parameter
tables — so a process compiles each kernel a few times, not once per scene. The engine imports
nothing from the command line or the renderer.

Modules: :mod:`~tdem.engine.engine` (an engine's fields and kernels), :mod:`~tdem.engine.pool`
(engines shared by scenes), :mod:`~tdem.engine.scene_data` (the scene's run-time scalars),
:mod:`~tdem.engine.state` (particle fields), :mod:`~tdem.engine.neighbors` and
:mod:`~tdem.engine.neighbor_kernels` (the cell grid and the Verlet list), :mod:`~tdem.engine.walls`
(plane walls, mesh triangles), :mod:`~tdem.engine.forces` (the contact pass),
:mod:`~tdem.engine.integrate` (velocity Verlet, the stepping kernels), :mod:`~tdem.engine.views`
(field helpers).
"""
