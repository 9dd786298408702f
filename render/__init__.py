"""Headless renderer of spheres and meshes; installed as ``tdem.render``."""
