"""ParaView export of a run folder in VTK's XML formats, written here (no VTK needed).

``RUN_DIR/vtk/`` (by default) receives

- ``particles_<snapshot>.vtu``: one unstructured grid of vertex cells per snapshot, with point
  data ``radius`` (m), ``type`` (type id), ``id``, ``velocity`` (m/s), ``angular_velocity``
  (rad/s), ``speed`` (m/s) and ``cn`` (coordination number: spheres touched, across the periodic
  faces too in a periodic run);
- ``wall_<name>.vtp`` (polygons) and ``wall_<name>.stl`` for every wall;
- ``run.pvd``: the time series (``timestep`` in s), particles as part 0 and each wall as a
  further part at every time, so that opening this one file in ParaView shows the whole run.

Arrays are stored inline as base64 ``binary`` data with a UInt64 byte-count header, in the
machine's byte order (declared in the file).
"""
from __future__ import annotations

import base64
import sys
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .colors import coordination_numbers
from .scene import RunScene

#: VTK cell type of a single point.
VTK_VERTEX = 1
#: VTK type names of the NumPy dtypes written here.
VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32", np.dtype(np.int64): "Int64",
             np.dtype(np.int32): "Int32", np.dtype(np.uint8): "UInt8"}
BYTE_ORDER = "LittleEndian" if sys.byteorder == "little" else "BigEndian"


def _data_array(name: str, values: np.ndarray) -> str:
    values = np.ascontiguousarray(values)
    if values.dtype not in VTK_TYPES:
        raise TypeError(f"no VTK type for {values.dtype} ({name})")
    components = 1 if values.ndim == 1 else values.shape[1]
    raw = values.tobytes()
    payload = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
    return (f'<DataArray type="{VTK_TYPES[values.dtype]}" Name={quoteattr(name)} '
            f'NumberOfComponents="{components}" format="binary">{payload}</DataArray>')


def _header(kind: str) -> str:
    return (f'<?xml version="1.0"?>\n<VTKFile type="{kind}" version="1.0" byte_order="{BYTE_ORDER}" '
            f'header_type="UInt64">\n')


def write_vtu_points(path, position: np.ndarray, point_data: dict) -> Path:
    """Points (N, 3) in m as vertex cells, with ``point_data`` {name: (N,) or (N, k) array}."""
    path = Path(path)
    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    n = len(position)
    arrays = "".join(_data_array(name, values) for name, values in point_data.items())
    text = (_header("UnstructuredGrid") + "<UnstructuredGrid>\n"
            f'<Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n'
            f"<PointData>{arrays}</PointData>\n"
            f"<Points>{_data_array('Points', position)}</Points>\n"
            "<Cells>"
            + _data_array("connectivity", np.arange(n, dtype=np.int64))
            + _data_array("offsets", np.arange(1, n + 1, dtype=np.int64))
            + _data_array("types", np.full(n, VTK_VERTEX, dtype=np.uint8))
            + "</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
    path.write_text(text, encoding="ascii")
    return path


def write_vtp_mesh(path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """A triangle mesh (vertices (V, 3) in m, faces (F, 3)) as VTK PolyData polygons."""
    path = Path(path)
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    text = (_header("PolyData") + "<PolyData>\n"
            f'<Piece NumberOfPoints="{len(vertices)}" NumberOfVerts="0" NumberOfLines="0" '
            f'NumberOfStrips="0" NumberOfPolys="{len(faces)}">\n'
            f"<Points>{_data_array('Points', vertices)}</Points>\n"
            "<Polys>" + _data_array("connectivity", faces.reshape(-1))
            + _data_array("offsets", 3 * np.arange(1, len(faces) + 1, dtype=np.int64))
            + "</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n")
    path.write_text(text, encoding="ascii")
    return path


def write_pvd(path, entries) -> Path:
    """A ParaView collection: ``entries`` of (time in s, part, file name relative to ``path``)."""
    path = Path(path)
    lines = [f'<DataSet timestep="{float(time):.17g}" group="" part="{part}" file={quoteattr(str(name))}/>'
             for time, part, name in entries]
    path.write_text(_header("Collection") + "<Collection>\n" + "\n".join(lines)
                    + "\n</Collection>\n</VTKFile>\n", encoding="ascii")
    return path


def _safe_name(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


@dataclass
class ExportResult:
    out_dir: Path
    pvd: Path
    particle_files: list = field(default_factory=list)
    wall_files: list = field(default_factory=list)


def export_run_vtk(run_dir, out_dir=None, contact_tolerance: float = 0.0, progress=sys.stderr) -> ExportResult:
    """Write the VTK files of every complete snapshot (``/final`` when there are none) and of the
    walls of ``run_dir`` into ``out_dir`` (default ``RUN_DIR/vtk``)."""
    import trimesh

    from tdem.geometry.stl import write_stl

    run = RunScene.open(run_dir)
    out_dir = Path(out_dir) if out_dir is not None else Path(run_dir) / "vtk"
    out_dir.mkdir(parents=True, exist_ok=True)
    result = ExportResult(out_dir, out_dir / "run.pvd")
    wall_names = []
    for wall in run.walls:
        stem = f"wall_{_safe_name(wall.name)}"
        vtp = write_vtp_mesh(out_dir / f"{stem}.vtp", wall.vertices, wall.faces)
        stl = write_stl(trimesh.Trimesh(wall.vertices, wall.faces, process=False), out_dir / f"{stem}.stl")
        result.wall_files += [vtp, stl]
        wall_names.append(vtp.name)
    names = run.snapshot_names or (["final"] if run.has_final() else [])
    entries = []
    for number, name in enumerate(names, start=1):
        frame = run.read(name)
        angular = _read_dataset(run, name, "angular_velocity", (frame.count, 3))
        point_data = {
            "radius": frame.radius.astype(np.float64),
            "type": frame.type.astype(np.int32),
            "id": np.asarray(frame.id, dtype=np.int64),
            "velocity": frame.velocity.astype(np.float64),
            "angular_velocity": angular.astype(np.float64),
            "speed": np.linalg.norm(frame.velocity, axis=1),
            "cn": coordination_numbers(frame.position, frame.radius, contact_tolerance, run.periodic).astype(np.int32),
        }
        path = write_vtu_points(out_dir / f"particles_{name}.vtu", frame.position, point_data)
        result.particle_files.append(path)
        entries.append((frame.time, 0, path.name))
        entries.extend((frame.time, part, wall) for part, wall in enumerate(wall_names, start=1))
        if progress is not None:
            print(f"export vtk: {number}/{len(names)} (t = {frame.time:.3f} s, {frame.count} particles)",
                  file=progress, flush=True)
    write_pvd(result.pvd, entries)
    return result


def _read_dataset(run: RunScene, name: str, key: str, shape) -> np.ndarray:
    from tdem.io.run_folder import RunFile

    with RunFile(run.run_dir) as run_file:
        group = run_file.group(name)
        return group[key][()] if key in group else np.zeros(shape)
