"""Case files: TOML → one validated, frozen :class:`CaseSpec` (SI units throughout).

Every refusal is a :class:`CaseError` naming the file, the key and the reason, raised before any
Taichi field is allocated.

Modules:

- :mod:`~tdem.case.schema` — every key of every table (:class:`~tdem.case.schema.Key`: kind,
  default, check), declared once; :class:`CaseError`;
- :mod:`~tdem.case.spec` — the validated case, frozen dataclasses (:class:`CaseSpec`);
- :mod:`~tdem.case.sizes` — a particle type's sizes: one diameter or a size distribution, drawn;
- :mod:`~tdem.case.periodic` — a domain's periodic sides: the minimum image, wrapping, periodic
  k-d tree frames and image spheres (one owner for insertion, checks, import, analysis, render);
- :mod:`~tdem.case.parse` — :func:`parse_case`: the quick preset, the overrides, one function per
  table;
- :mod:`~tdem.case.checks` — refusals across tables (slot parameters, memory, explicit particles);
- :mod:`~tdem.case.overrides` — the ``--set KEY=VALUE`` grammar;
- :mod:`~tdem.case.files` — :func:`load_case`, :func:`resolved_toml`, the shipped thesis cases;
- :mod:`~tdem.case.wall_mesh` — the triangle meshes a case's walls name: read, welded, checked,
  and the closest-feature contact rule the kernels apply.
"""
from tdem.case.checks import initial_overlaps
from tdem.case.files import case_path_for_model, load_case, package_cases_folder, resolved_toml, tomllib
from tdem.case.overrides import parse_override
from tdem.case.parse import QUICK_NAME_SUFFIX, parse_case
from tdem.case.schema import STANDARD_GRAVITY, WALL_KEYS, CaseError
from tdem.case.spec import CaseSpec

__all__ = ["CaseError", "CaseSpec", "STANDARD_GRAVITY", "WALL_KEYS", "QUICK_NAME_SUFFIX", "case_path_for_model",
           "initial_overlaps", "load_case", "package_cases_folder", "parse_case", "parse_override", "resolved_toml",
           "tomllib"]
