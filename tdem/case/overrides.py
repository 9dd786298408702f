"""The ``--set KEY=VALUE`` grammar: dotted keys (``simulation.duration``,
``material.grain.youngs_modulus``, ``material[0].density``) and TOML values, applied to a raw
case before it is validated."""
from __future__ import annotations

import sys
from typing import Any

from tdem.case.schema import TOP_LEVEL_ARRAYS, TOP_LEVEL_TABLES, CaseError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib



def _deep_copy(value):
    if isinstance(value, dict):
        return {key: _deep_copy(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_deep_copy(item) for item in value]
    return value


def parse_override(text: str) -> tuple[str, Any]:
    """``"simulation.duration=0.5"`` → ``("simulation.duration", 0.5)``; the value is read as a
    TOML value (numbers, booleans, arrays, quoted strings), else taken as a bare string."""
    if "=" not in text:
        raise ValueError(f"--set expects key=value, got {text!r}")
    key, value_text = (part.strip() for part in text.split("=", 1))
    try:
        value = tomllib.loads(f"value = {value_text}")["value"]
    except tomllib.TOMLDecodeError:
        value = value_text
    return key, value


def _set_nested(file, where, entry: dict, keys: list, value):
    """``entry[k0][k1]… = value``: a key of a table-valued key (``diameter.sigma`` of a size
    distribution) reached through the tables it names."""
    for depth, key in enumerate(keys[:-1]):
        inner = entry.get(key)
        if not isinstance(inner, dict):
            raise CaseError(file, where, f"{'.'.join(keys[:depth + 1])} is not a table here (it is {inner!r})")
        entry = inner
    entry[keys[-1]] = value


def _apply_override(file, raw, dotted, value, where=None):
    parts = dotted.split(".")
    head, rest = parts[0], parts[1:]
    index = None
    where = where or f"--set {dotted}"
    if "[" in head and head.endswith("]"):
        head, index_text = head[:-1].split("[", 1)
        if not index_text.isdigit():
            raise CaseError(file, where, f"expected {head}[<index>] with a whole number")
        index = int(index_text)
    if head in TOP_LEVEL_TABLES:
        if len(rest) != 1:
            raise CaseError(file, where, f"expected {head}.<key>")
        raw.setdefault(head, {})[rest[0]] = value
        return
    if head in TOP_LEVEL_ARRAYS:
        entries = raw.get(head, [])
        if index is None:
            if len(rest) < 2:
                raise CaseError(file, where, f"expected {head}.<name>.<key> or {head}[<index>].<key>")
            matches = [entry for entry in entries if entry.get("name") == rest[0]]
            if not matches:
                raise CaseError(file, where, f"no [[{head}]] named {rest[0]!r}")
            _set_nested(file, where, matches[0], rest[1:], value)
            return
        if not rest or not 0 <= index < len(entries):
            raise CaseError(file, where, f"expected {head}[<index>].<key> with 0 <= index < {len(entries)}")
        _set_nested(file, where, entries[index], rest, value)
        return
    raise CaseError(file, where, f"unknown table {head!r}")
