"""The backend: Taichi, chosen and started once per process.

Modules:

- :mod:`~tdem.backend.taichi_api` — the one import of Taichi (upstream, or a maintained fork named
  by ``TDEM_TAICHI``): every kernel takes ``ti`` from here;
- :mod:`~tdem.backend.runtime` — Taichi's start-up (``--arch``, ``--threads``), the CPUs the
  process may use (affinity, cgroup quota) and the lanes of the stepping kernels.
"""
