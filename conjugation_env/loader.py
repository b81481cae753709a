"""One loader for the project's data files: TOML and YAML mappings.

Scene files and sweep specs are data, never code: TOML through :mod:`tomllib`,
YAML through ``yaml.safe_load`` (no Python objects, no tags that run code).
:func:`load_mapping` reads a file by its suffix (``.toml``, ``.yaml``,
``.yml``); every failure (unreadable file, unknown suffix, malformed text, a
top level that is not a table) raises the caller's ``error`` class with a
message that names the file and the problem.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

__all__ = ["SUFFIXES", "load_mapping", "parse_mapping"]

#: File suffixes and their formats.
SUFFIXES = {".toml": "TOML", ".yaml": "YAML", ".yml": "YAML"}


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
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise error(f"{label}: expected a table at the top level, got "
                    f"{type(data).__name__}")
    return data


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
