"""Validation suite: the paper's claims re-measured on this simulator (issue 8).

``conjugation-env validate [--quick] [--out DIR] [--seed-base S]`` calls
:func:`run_validation`, which runs the experiments of the paper
(Goñi-Moreno & Amos, "Discrete modelling of bacterial conjugation dynamics",
sections *Validation*, *Internal cell program*, *Effects of mixing*) on the
shipped scenes, judges each claim by a criterion fixed in advance, writes
figures and a summary table (``summary.csv``, ``summary.md``, raw numbers in
``results.json``) under ``out``, prints the table and returns its rows.

A claim the simulator does not reproduce is reported as FAIL, with its
figures; no criterion is tuned to pass.  Every replicate ``k`` (0, 1, ...) of
every condition uses seed ``seed_base + k`` (the same seeds across the
conditions of one experiment: common random numbers; the tests still treat
the conditions as independent samples).  Replicates run in a process pool of
two workers by default (``--workers N``; ``--backend ray [--address ADDR]``
sends them to Ray, see :mod:`conjugation_env.parallel`); results do not depend
on the number of workers or the backend.  Every simulation runs through the
run service (:mod:`conjugation_env.runs`) and samples on its grid: the sample
at minute t after iteration :func:`~conjugation_env.runs.sample_iteration`
(the first iteration at or after t), as the CLI's metrics.

Statistics (:mod:`.stats`): one-sided tests at alpha = 0.05 (scipy.stats):
Welch's t-test for "A > B" between conditions (Mann-Whitney U reported beside
it), a one-sample t-test for "mean > 0", label permutations for the
clustering.

The package:

* :mod:`.registry`: the :class:`Experiment` interface and the registry
  (:func:`register`, :func:`registered`);
* :mod:`.experiments`: one module per experiment, each with its claims and
  criteria (its docstring), its full and quick sizes, its simulation, task
  list, runtime estimate, evaluation, figure and notes:
  1. :mod:`~.experiments.conjugation`, 2. :mod:`~.experiments.channel`,
  3. :mod:`~.experiments.oscillator`, 4. :mod:`~.experiments.mixing`,
  5. :mod:`~.experiments.geometry`;
* :mod:`.stats`: the criteria helpers; :mod:`.report`: result rows, report
  files, figure helpers; :mod:`.suite`: the runner.

Run sizes: each experiment's ``FULL`` and ``QUICK``; ``run_validation(...,
sizes={"mixing": {"replicates": 2}})`` overrides them (a tiny run for tests),
``experiments=("conjugation",)`` runs a subset.
"""

from __future__ import annotations

from .registry import Evaluation, Experiment, Task, get, register, registered, unregister
from .report import ROW_KEYS
from .stats import (
    ALPHA,
    contact_enrichment,
    first_transconjugant_time,
    interstrain_share,
    mann_whitney_greater,
    mean_greater_than_zero,
    median_censored,
    pooled_enrichment,
    welch_greater,
)
from .suite import Plan, make_plan, run_validation

__all__ = ["run_validation", "make_plan", "Plan", "ROW_KEYS", "ALPHA", "Experiment", "Task",
           "Evaluation", "register", "unregister", "registered", "get",
           "first_transconjugant_time", "median_censored", "contact_enrichment",
           "pooled_enrichment", "interstrain_share", "welch_greater", "mann_whitney_greater",
           "mean_greater_than_zero"]
