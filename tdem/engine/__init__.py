"""The engine: particle state, neighbour list, walls, the force pass and the integrator.

Every kernel here is compiled once per process for each choice of what it contains (the contact
slots, whether the scene has mesh walls, one thread or many) and fed the scene as data: arrays
(Taichi ndarrays, any size) and run-time scalars. Two Simulations of different scenes with the
same physics so share their compiled kernels, and Taichi's offline cache (``~/.cache/taichi``)
keeps them for later processes. The engine imports nothing from the command line or the
renderer.
"""
