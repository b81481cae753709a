"""The stability suite: quick tests always run; ``@pytest.mark.slow`` ones only with
``CONJUGATION_ENV_SLOW=1`` (they take minutes each).

With ``CONJUGATION_ENV_STABILITY_REPORT=PATH`` every test's invariant checkers append
one JSON line each to PATH (test id, outcome, checks, worst overlap, counts): the
figures of the hard-case table."""

from __future__ import annotations

import json
import os
from pathlib import Path

import matplotlib
import pytest

from .invariants import InvariantChecker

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


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    InvariantChecker.made.clear()
    outcome = yield
    path = os.environ.get("CONJUGATION_ENV_STABILITY_REPORT", "")
    if not path or not InvariantChecker.made:
        return
    failed = outcome.excinfo is not None
    with open(path, "a", encoding="utf-8") as f:
        for k, chk in enumerate(InvariantChecker.made):
            row = {"test": item.nodeid, "checker": k, "raised": failed,
                   "error": str(outcome.excinfo[1])[:200] if failed else "",
                   **chk.summary()}
            f.write(json.dumps(row) + "\n")
    InvariantChecker.made.clear()
