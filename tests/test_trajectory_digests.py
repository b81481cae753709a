"""Every trajectory is bit-identical to the recorded one (see :mod:`tests.trajectory_digests`).

The recorded digests hold on the machine that wrote them (same CPU features and
binaries); elsewhere the comparison is skipped with the differences named.  A
deliberate model change rewrites them: ``python -m tests.trajectory_digests --write``.
"""

from __future__ import annotations

import json

import pytest

from tests import trajectory_digests as td

STORED = json.loads(td.DATA.read_text())


def _same_machine() -> None:
    here, there = td.fingerprint(), STORED["fingerprint"]
    differ = sorted(k for k in here if here[k] != there.get(k))
    if differ:
        pytest.skip(f"digests were recorded on another machine ({', '.join(differ)} differ): "
                    "floating-point results are bit-identical only for the same binaries "
                    "on the same CPU features")


def test_every_case_is_recorded():
    assert set(STORED["digests"]) == set(td.cases())


@pytest.mark.parametrize("case", sorted(td.cases()))
def test_trajectory_unchanged(case):
    _same_machine()
    assert td.cases()[case]() == STORED["digests"][case], (
        f"{case}: the trajectory changed; if the model change is deliberate, measure it "
        "against the validation and rewrite the digests (python -m tests.trajectory_digests "
        "--write)")
