"""Parametric geometry builders (triangle meshes) for the thesis scenes; installed as ``tdem.geometry``."""
