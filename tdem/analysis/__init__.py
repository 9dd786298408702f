"""Analysis of packings (coordination, RDF, packing density, Voronoi, segregation): plain NumPy/SciPy, no Taichi."""
