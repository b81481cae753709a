"""One loader for the project's data files: TOML and YAML mappings.

Scene files and sweep specs are data, never code: TOML through :mod:`tomllib`,
YAML through ``yaml.safe_load`` (no Python objects, no tags that run code).
:func:`load_mapping` reads a file by its suffix (``.toml``, ``.yaml``,
``.yml``); every failure (unreadable file, unknown suffix, malformed text, a
top level that is not a table, tables and lists nested deeper than
:data:`MAX_DEPTH` levels, more than :data:`MAX_VALUES` values) raises the
caller's ``error`` class with a one-line message that names the file and the
problem.  The size limits keep a small hostile file (500 nested arrays in 1 KB, a
YAML alias "bomb" whose few lines name a billion values) from exhausting the
parser's recursion or the validators' time.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

__all__ = ["SUFFIXES", "MAX_DEPTH", "MAX_VALUES", "load_mapping", "parse_mapping", "check_size"]

#: File suffixes and their formats.
SUFFIXES = {".toml": "TOML", ".yaml": "YAML", ".yml": "YAML"}
#: The deepest nesting of tables and lists a data file may have (the top-level table is
#: level 1; the shipped scenes and sweep specs reach 6).
MAX_DEPTH = 32
#: The most values (tables, lists and scalars; a YAML alias counts as many values as
#: it names, each time it is used) a data file may hold.
MAX_VALUES = 1_000_000


def parse_mapping(text: str, suffix: str, label: str,
                  error: type[Exception] = ValueError) -> Mapping[str, Any]:
    """Parse ``text`` as the format of ``suffix``; ``{}`` for an empty YAML document."""
    fmt = SUFFIXES.get(suffix.lower())
    if fmt is None:
        raise error(f"{label}: unknown format {suffix!r} (use .toml, .yaml or .yml)")
    try:
        data = tomllib.loads(text) if fmt == "TOML" else yaml.safe_load(text)
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as e:
        raise error(f"{label}: malformed {fmt}: {e}") from None
    except RecursionError:
        raise error(f"{label}: tables and lists nested too deeply for the {fmt} parser; "
                    f"expected at most {MAX_DEPTH} levels") from None
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise error(f"{label}: expected a table at the top level, got "
                    f"{type(data).__name__}")
    check_size(data, label, error)
    return data


def check_size(data: Any, label: str, error: type[Exception]) -> None:
    """Raise ``error`` if ``data`` nests deeper than :data:`MAX_DEPTH` levels or holds
    more than :data:`MAX_VALUES` values (walked without recursion, so a YAML
    structure that contains itself ends at the depth limit)."""
    stack = [(data, 1)]
    values = 0
    while stack:
        value, depth = stack.pop()
        values += 1
        if values > MAX_VALUES:
            raise error(f"{label}: more than {MAX_VALUES} values (tables, lists and "
                        "scalars; YAML aliases count each time they are used)")
        if isinstance(value, Mapping):
            children: Any = value.values()
        elif isinstance(value, list):
            children = value
        else:
            continue
        if depth > MAX_DEPTH:
            raise error(f"{label}: tables and lists nested deeper than {MAX_DEPTH} levels")
        stack.extend((child, depth + 1) for child in children)


def load_mapping(path: str | Path, what: str, error: type[Exception] = ValueError
                 ) -> Mapping[str, Any]:
    """Read and parse the data file ``path``; ``what`` names it in errors
    (``"scene file"``, ``"sweep spec"``)."""
    path = Path(path)
    label = f"{what} {path}"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{label}: cannot be read: {e}") from None
    return parse_mapping(text, path.suffix, label, error)
