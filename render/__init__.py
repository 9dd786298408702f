"""tdem.render: headless frames, videos and the ParaView export of run folders, on the CPU.

- :mod:`.camera` perspective and orthographic cameras (pixel conventions, projection);
- :mod:`.views` the view presets ``iso``, ``side``, ``top``, ``ramp``, ``section``;
- :mod:`.scene` run folders, particle snapshots and walls as the renderer reads them;
- :mod:`.colors` colour by type, speed, height, diameter or coordination number, and the legend;
- :mod:`.raster` the rasterizer (buffers, walls' triangle forms, a frame's phases) and
  :mod:`.raster_kernels` its Taichi kernels (sphere z-buffer, shading, translucent walls, edges);
  :mod:`.sphere_cuts` how a sphere is cut (the section plane, the faces of a periodic box);
- :mod:`.overlay` legend, time stamp and scale bar (Pillow);
- :mod:`.frames` :class:`~.frames.FrameRenderer` and :func:`~.frames.render_snapshot` (in a periodic
  scene, spheres cut at the periodic faces and their periodic images);
- :mod:`.video` ``tdem render``: PNGs and an MP4 per view;
- :mod:`.vtk` ``tdem export vtk``: .vtu/.vtp/.stl/.pvd;

The ``tdem render`` and ``tdem export vtk`` commands are :mod:`tdem.cli.render`'s. Nothing here
starts Taichi at import; the kernels run after :func:`tdem.backend.runtime.ensure_taichi`.
"""
