"""What a refused command prints: the shared check of the CLI tests."""
from __future__ import annotations

from typing import Any


def one_line_error(res: Any) -> str:
    """The one ``Error: ...`` line a refused command ends with (``res``: click's
    ``Result``; exit status 1 or 2, no traceback)."""
    assert res.exit_code in (1, 2), res.output
    assert "Traceback" not in res.output, res.output
    last = res.output.strip().splitlines()[-1]
    assert last.startswith("Error: "), res.output
    return last
