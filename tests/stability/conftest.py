"""The stability suite: quick tests always run; ``@pytest.mark.slow`` ones only with
``CONJUGATION_ENV_SLOW=1`` (they take minutes each)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

HERE = Path(__file__).parent.resolve()


def slow_enabled() -> bool:
    return os.environ.get("CONJUGATION_ENV_SLOW", "") == "1"


def pytest_collection_modifyitems(config, items):
    if slow_enabled():
        return
    skip = pytest.mark.skip(reason="slow stability test: set CONJUGATION_ENV_SLOW=1 to run it")
    for item in items:
        if HERE in Path(str(item.fspath)).resolve().parents and "slow" in item.keywords:
            item.add_marker(skip)
