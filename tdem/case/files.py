"""Case files on disk: :func:`load_case` (TOML → :class:`~tdem.case.spec.CaseSpec`),
:func:`resolved_toml` (the resolved case a run folder keeps) and the thesis scenes shipped with
the package, found by name (:func:`case_path_for_model`)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import tomli_w

from tdem.case.parse import parse_case
from tdem.case.schema import CaseError
from tdem.case.spec import CaseSpec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib




def load_case(path: str | Path, overrides: dict[str, Any] | None = None, quick: bool = False) -> CaseSpec:
    """Read and validate a case file (TOML); ``quick`` applies the quick preset (see
    :func:`parse_case`). Raises :class:`CaseError` on any invalid input."""
    path = Path(path)
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise CaseError(file, "(file)", f"cannot read the case file: {error.strerror}") from None
    except UnicodeDecodeError as error:
        raise CaseError(file, "(file)", f"not a text file: byte 0x{error.object[error.start]:02x} at offset "
                        f"{error.start} is not UTF-8 (a case file is TOML text; is this the right file?)") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise CaseError(file, "(syntax)", f"not valid TOML: {error}") from None
    return parse_case(raw, source=file, overrides=overrides, quick=quick)


def resolved_toml(case: CaseSpec) -> str:
    """The resolved case (every default filled in, overrides applied) as TOML text."""
    def without_none(value):
        if isinstance(value, dict):
            return {key: without_none(item) for key, item in value.items() if item is not None}
        if isinstance(value, list):
            return [without_none(item) for item in value]
        return value
    tables = {key: value for key, value in without_none(case.resolved).items() if value != []}
    return tomli_w.dumps(tables)


def package_cases_folder() -> Path:
    """The case files shipped as ``tdem.cases`` (the checkout's cases/ in a source or editable
    install, the installed copy otherwise)."""
    import importlib

    return Path(next(iter(importlib.import_module("tdem.cases").__path__)))


def case_path_for_model(model: str) -> Path:
    """Where `--model NAME` finds cases/model_NAME.toml: the working directory's cases/ first,
    then the copy shipped with the package."""
    stem = model if model.startswith(("model_", "zhang")) else f"model_{model}"
    package_cases = package_cases_folder()
    candidates = [Path.cwd() / "cases" / f"{stem}.toml", package_cases / f"{stem}.toml"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    available = sorted({path.stem for folder in (Path.cwd() / "cases", package_cases)
                        if folder.is_dir() for path in folder.glob("*.toml")})
    raise CaseError(stem + ".toml", "--model",
                    f"no case file for model {model!r} (looked in {', '.join(map(str, candidates))}); "
                    f"available: {', '.join(available) or 'none'}; or give --case PATH")
