"""The engine: particle state, neighbour list, walls, the force pass and the integrator.

An :class:`~tdem.engine.engine.Engine` holds every field a scene needs, sized for a class of
scenes, and the kernels compiled for them; scenes of the same physics share engines
(:mod:`tdem.engine.pool`) and reach the kernels as data — scene scalars, walls, parameter
tables — so a process compiles each kernel a few times, not once per scene. The engine imports
nothing from the command line or the renderer.
"""
