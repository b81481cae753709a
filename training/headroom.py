"""Is there a per-seed best mixing time for a closed-loop policy to find?

::

    python -m training.headroom --seeds 30 --times 220,320,420 --replicates 3 --workers 2

The tuned schedule mixes every colony at the same minute; the oracle, which picks
the best minute for each seed after the fact, scores higher, but part of that,
perhaps all, is the luck of picking the best of many noisy outcomes.  A
closed-loop policy can only gain over the tuned schedule if seeds differ in
*which* minute is best, beyond what chance alone gives.  This measures that
directly, with replicates: for each training seed the colony is grown, without
mixing, to each mixing minute, and from that one state the episode is finished
``--replicates`` times (mix at that minute, never again), replicate 0 with the
env's own random stream (restored with the state; the rebuilt contact caches make
it a slightly different episode from the env's), the others with independent
streams (seeded from seed, minute and replicate).  The final Y over seeds x
minutes x replicates is a two-way layout with replication:

* the replicate standard deviation is the noise of one episode (what happens
  after the mix);
* the seed x minute interaction is the part of a seed's best minute that is
  real: its variance (F test against the replicate noise, and a one-sided 95 %
  upper bound) bounds what any policy choosing among these minutes per seed
  could add over the best single minute: about ``E[max of T normals]`` times
  the interaction standard deviation for ``T`` minutes.

Only for envs whose action is whether to mix (Mixing-v0, or Conjugation-v0 with
``action_mode`` ``"mix"``).  Training seeds only (below the held-out 10 000).

**Any open-loop protocols** (``--protocols``, e.g. Flow-v0's constant flows)::

    python -m training.headroom --env-id conjugation_env/Flow-v0 --seeds 30 \
        --protocols constant:0,constant:37.5,constant:75,constant:112.5,constant:150

branch at the episode's start instead: each seed's colony is grown to the start
once, and every protocol (an agent name of :func:`agents.make_agent`) runs the
whole episode ``--replicates`` times from that state, each replicate with its own
independent random stream (seeded from seed, protocol index and replicate; none
is the env's own).  The layout and the test are the same, with protocols in place
of minutes: the seed x protocol interaction bounds what a policy choosing a
protocol per colony, from what it sees at the start, could add over the best
single one.  (A closed-loop policy may also change course within an episode; the
test does not bound that part.)
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["replicate_final_y", "replicate_protocols", "interaction_test", "main"]

ENV_ID = "conjugation_env/Mixing-v0"
#: Held-out evaluation seeds start here (training seeds stay below).
HELD_OUT = 10_000


def _copies(sim: Any) -> Callable[[], Any]:
    """A maker of independent copies of ``sim``'s state now (each a new Simulator
    rebuilt from the same saved arrays)."""
    from conjugation_env.sim import Simulator

    meta, arrays = sim.to_state()
    meta = copy.deepcopy(meta)
    arrays = {name: np.array(v, copy=True) for name, v in arrays.items()}
    return lambda: Simulator.from_state(copy.deepcopy(meta),
                                        {name: v.copy() for name, v in arrays.items()})


def _seed_runs(seed: int, env_id: str, env_kwargs: Mapping[str, Any], times: Sequence[float],
               replicates: int) -> list[list[float]]:
    """Final Y of one seed: ``[minute][replicate]``."""
    from conjugation_env.envs import make  # registers the ids

    env = make(env_id, **dict(env_kwargs))
    base = env.unwrapped
    if getattr(base, "action_mode", None) != "mix":
        raise ValueError(f"env_id={env_id!r}: the replicate test needs an env whose action is "
                         f"whether to mix (action_mode 'mix'), not {base.action_mode!r}")
    out = []
    for minute in times:
        base.reset(seed=seed)
        k = 0
        while base.sim.minutes < minute - 1e-9 and k < base.n_decisions:
            base.step(0)
            k += 1
        if abs(base.sim.minutes - minute) > 1e-6 or k >= base.n_decisions:
            raise ValueError(f"times: {minute:g} min is not a decision instant of {env_id} "
                             f"(decisions at {base.sim.minutes:g} min and so on)")
        fresh = _copies(base.sim)
        ys = []
        for r in range(replicates):
            sim = fresh()
            if r > 0:  # an independent stream from the mix on
                sim.rng = np.random.default_rng([seed, int(round(minute)), r])
            base.resume(sim, k)  # the whole mixing budget; rewards from sim's Y
            base.step(1)
            for _ in range(base.n_decisions - k - 1):
                base.step(0)
            ys.append(float(sim.Y))
        out.append(ys)
    env.close()
    return out


def _protocol_runs(seed: int, env_id: str, env_kwargs: Mapping[str, Any],
                   protocols: Sequence[str], replicates: int) -> list[list[float]]:
    """Final Y of one seed: ``[protocol][replicate]``, every run from the episode's
    start state with an independent random stream."""
    from agents import make_agent
    from conjugation_env.envs import make  # registers the ids

    env = make(env_id, **dict(env_kwargs))
    base = env.unwrapped
    base.reset(seed=seed)
    fresh = _copies(base.sim)
    out = []
    for j, name in enumerate(protocols):
        agent = make_agent(name, env)
        ys = []
        for r in range(replicates):
            sim = fresh()
            sim.rng = np.random.default_rng([seed, j, r, 1])
            obs, info = base.resume(sim, 0)
            agent.reset(seed=seed)
            for _ in range(base.n_decisions):
                obs, _, terminated, _, info = base.step(agent.act(obs, info))
                if terminated:
                    break
            ys.append(float(sim.Y))
        out.append(ys)
    env.close()
    return out


def _check_layout(seeds: Sequence[int], choices: Sequence[Any], what: str, noun: str,
                  replicates: int, workers: int) -> list[int]:
    seeds = [int(s) for s in seeds]
    if not seeds or min(seeds) < 0 or max(seeds) >= HELD_OUT:
        raise ValueError(f"seeds={seeds!r}: expected training seeds in [0, {HELD_OUT})")
    if len(choices) < 2:
        raise ValueError(f"{what}={list(choices)!r}: expected at least 2 {noun}")
    if replicates < 2:
        raise ValueError(f"replicates={replicates}: expected >= 2 (the noise needs two)")
    if workers < 1:
        raise ValueError(f"workers={workers}: expected >= 1")
    return seeds


def _map(run: Any, seeds: list[int], workers: int) -> np.ndarray:
    if workers == 1:
        rows = [run(s) for s in seeds]
    else:
        with ProcessPoolExecutor(workers) as pool:
            rows = list(pool.map(run, seeds))
    return np.array(rows, dtype=float)


def replicate_protocols(seeds: Sequence[int], protocols: Sequence[str], replicates: int, *,
                        env_id: str, env_kwargs: Mapping[str, Any] | None = None,
                        workers: int = 1) -> np.ndarray:
    """Final Y, ``(seeds, protocols, replicates)``: each seed's episode run under each
    open-loop protocol (agent names) ``replicates`` times from its start state, each
    run with an independent random stream (see the module docstring)."""
    seeds = _check_layout(seeds, protocols, "protocols", "agent names", replicates,
                          workers)
    run = partial(_protocol_runs, env_id=env_id, env_kwargs=dict(env_kwargs or {}),
                  protocols=[str(p) for p in protocols], replicates=int(replicates))
    return _map(run, seeds, workers)


def replicate_final_y(seeds: Sequence[int], times: Sequence[float], replicates: int, *,
                      env_id: str = ENV_ID, env_kwargs: Mapping[str, Any] | None = None,
                      workers: int = 1) -> np.ndarray:
    """Final Y, ``(seeds, times, replicates)``: each seed grown unmixed to each minute of
    ``times`` (decision instants) and finished ``replicates`` times from that state with
    one mix there (see the module docstring)."""
    seeds = _check_layout(seeds, times, "times", "mixing minutes", replicates, workers)
    run = partial(_seed_runs, env_id=env_id, env_kwargs=dict(env_kwargs or {}),
                  times=[float(t) for t in times], replicates=int(replicates))
    return _map(run, seeds, workers)


def interaction_test(y: np.ndarray, *, level: float = 0.95) -> dict[str, Any]:
    """Two-way layout with replication, ``y`` of shape ``(seeds, times, replicates)``:
    the minute means, the replicate noise, the seed x minute interaction (its variance
    estimate, F test, one-sided ``level`` upper bound) and the gain a per-seed choice
    among the minutes could add over the best single minute (at the estimate and at the
    bound), all in units of Y."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 3 or min(y.shape) < 2:
        raise ValueError(f"y of shape {y.shape}: expected (seeds, times, replicates), each >= 2")
    s, t, r = y.shape
    cell = y.mean(axis=2)
    ms_err = float(((y - cell[:, :, None]) ** 2).sum() / (s * t * (r - 1)))
    inter = cell - cell.mean(axis=1, keepdims=True) - cell.mean(axis=0, keepdims=True) + cell.mean()
    df1, df2 = (s - 1) * (t - 1), s * t * (r - 1)
    ms_int = float(r * (inter ** 2).sum() / df1)
    f = ms_int / ms_err if ms_err > 0 else math.inf
    # ms_int / ms_err ~ theta F(df1, df2), theta = 1 + r var_int / var_err
    theta_hi = f / float(stats.f.ppf(1.0 - level, df1, df2))
    var_int = max(0.0, (ms_int - ms_err) / r)
    var_hi = max(0.0, (theta_hi - 1.0) * ms_err / r)
    # E[max of t standard normals], by quadrature of the density of the maximum
    grid = np.linspace(-8.0, 8.0, 4001)
    e_max = float(np.trapezoid(grid * t * stats.norm.pdf(grid) * stats.norm.cdf(grid) ** (t - 1),
                               grid))
    means = cell.mean(axis=0)
    return {"seeds": s, "times": t, "replicates": r,
            "minute_means": means.tolist(), "best_minute_index": int(np.argmax(means)),
            "noise_sd": math.sqrt(ms_err), "interaction_var": var_int,
            "interaction_sd": math.sqrt(var_int), "F": f,
            "p": float(stats.f.sf(f, df1, df2)), "df": [df1, df2],
            "interaction_sd_upper": math.sqrt(var_hi), "level": level,
            "per_seed_gain": e_max * math.sqrt(var_int),
            "per_seed_gain_upper": e_max * math.sqrt(var_hi)}


def _write(path: Path, doc: dict[str, Any]) -> None:
    """Atomic JSON write (a temporary file in the same folder, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env-id", default=ENV_ID)
    ap.add_argument("--seeds", type=int, default=30, help="training seeds 0..N-1 (default 30)")
    ap.add_argument("--times", default="220,320,420",
                    help="mixing minutes, decision instants (default 220,320,420)")
    ap.add_argument("--protocols", default=None,
                    help="open-loop agent names instead of mixing minutes, run from the "
                         "start (e.g. constant:0,constant:75,constant:150)")
    ap.add_argument("--replicates", type=int, default=3, help="episodes per state (default 3)")
    ap.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--out", type=Path, default=None, help="write the result as JSON")
    a = ap.parse_args(argv)
    try:
        if a.protocols is not None:
            from .commands import split_names

            choices: list[Any] = split_names(a.protocols)
            what = "protocol"
            y = replicate_protocols(range(a.seeds), choices, a.replicates, env_id=a.env_id,
                                    workers=a.workers)
        else:
            choices, what = [float(x) for x in a.times.split(",")], "minute"
            y = replicate_final_y(range(a.seeds), choices, a.replicates, env_id=a.env_id,
                                  workers=a.workers)
    except ValueError as e:
        ap.error(str(e))
    res = interaction_test(y)
    names = [f"{c:g}" if isinstance(c, float) else c for c in choices]
    print(f"{a.env_id}: {res['seeds']} training seeds x {what}s {', '.join(names)} x "
          f"{res['replicates']} replicates")
    print(f"mean final Y by {what}: " + ", ".join(
        f"{c}: {v:.4f}" for c, v in zip(names, res["minute_means"], strict=True)))
    print(f"replicate noise sd {res['noise_sd']:.4f}; seed x {what} interaction sd "
          f"{res['interaction_sd']:.4f} (F {res['F']:.2f}, p {res['p']:.2f}; one-sided 95 % "
          f"upper bound {res['interaction_sd_upper']:.4f})")
    print(f"gain of the best {what} per seed over the best single {what}: "
          f"{res['per_seed_gain']:+.4f} (upper bound {res['per_seed_gain_upper']:+.4f})")
    if a.out is not None:
        key = "protocols" if a.protocols is not None else "times"
        _write(a.out, {"env_id": a.env_id, key: choices, "final_Y": y.tolist(), **res})


if __name__ == "__main__":
    main()
