"""The compression guard's chain pressure (conjugation_env.sim.pressure): compression
held in a chain of contacts reaches the cells that feed it, and stops their growth."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import ParameterError, Parameters
from conjugation_env.sim.metrics import sample_metrics
from conjugation_env.sim.pressure import chain_pressure, chain_reach, contact_pressure

from .helpers import make_sim

SLOP = 0.1


def row_contacts(n: int, depth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A row of ``n`` cells end to end between two walls (row -1), every contact
    ``depth`` deep."""
    a = np.concatenate([[-1], np.arange(n)])
    b = np.concatenate([np.arange(n), [-1]])
    return a, b, np.full(n + 1, depth)


def test_a_uniformly_squeezed_row_bears_its_chain_not_just_its_own_contacts():
    """Each contact holds 0.5 beyond the slop, so a cell's own contacts hold 1.0; along
    the chain (transmission 0.9) every cell of a 40-cell row between two walls bears
    close to 1.0/(1 - 0.9) = 10."""
    a, b, d = row_contacts(40, SLOP + 0.5)
    own = chain_pressure(40, a, b, d, SLOP, 0.0)
    assert np.allclose(own, 1.0)
    chain = chain_pressure(40, a, b, d, SLOP, 0.9)
    assert np.all((9.0 < chain) & (chain <= 10.0))  # the walls push back at the ends


def test_contacts_at_the_slop_carry_no_pressure():
    """A relaxed packing (every contact at pymunk's collision slop) bears nothing."""
    a, b, d = row_contacts(40, SLOP)
    assert not chain_pressure(40, a, b, d, SLOP, 0.9).any()


def test_one_deep_contact_spreads_and_fades_along_the_row():
    a, b, d = row_contacts(40, SLOP)
    d[20] = SLOP + 2.0  # between cells 19 and 20
    p = chain_pressure(40, a, b, d, SLOP, 0.9)
    assert p[19] == p[20] > p[15] > p[5] > 0
    assert np.array_equal(p[:20], p[20:][::-1])  # symmetric about the contact


def test_chain_pressure_does_not_depend_on_the_contact_order():
    """pymunk lists contacts in a memory-address dependent order, shapes either way
    round: the pressure is bit for bit the same."""
    rng = np.random.default_rng(3)
    n = 300
    a = rng.integers(-1, n, 1500)
    b = rng.integers(0, n, 1500)
    keep = a != b
    a, b = a[keep], b[keep]
    d = rng.uniform(0, 3, len(a))
    p = chain_pressure(n, a, b, d, SLOP, 0.9)
    order = rng.permutation(len(a))
    flip = rng.random(len(a)) < 0.5
    a2, b2 = np.where(flip, b, a)[order], np.where(flip, a, b)[order]
    # a wall (-1) must stay first in its pair only through min/max, not by position
    assert np.array_equal(p, chain_pressure(n, a2, b2, d[order], SLOP, 0.9))
    count, deepest = contact_pressure(n, a, b, d)
    count2, deepest2 = contact_pressure(n, a2, b2, d[order])
    assert np.array_equal(count, count2) and np.array_equal(deepest, deepest2)


def test_chain_reach():
    assert chain_reach(0.0) == 0
    assert 0.9 ** (chain_reach(0.9) + 1) < 0.01 <= 0.9 ** chain_reach(0.9)


@pytest.mark.parametrize("value", [-0.1, 0.995, 1.0, float("nan")])
def test_compression_transmission_range_is_enforced(value):
    with pytest.raises(ParameterError, match=r"compression_transmission.*\[0, 0.99\]"):
        Parameters(compression_transmission=value)


def squeezed_row(transmission: float, **parameters):
    """Twelve cells end to end in a closed slot 2 units longer than the row, growing
    every 3 iterations (a guard threshold of 0.1 cell widths unless told otherwise:
    the mechanism at a threshold it reaches at once)."""
    n, pitch = 12, 15.25
    x0, x1 = 20.0, 20.0 + n * pitch + 2.0
    walls = [{"points": [[x0 - 5, 14], [x1 + 5, 14], [x1 + 5, 36], [x0 - 5, 36],
                         [x0 - 5, 14]], "radius": 5}]
    pops = [{"role": "recipient", "count": n, "placement": "lattice", "orientation": 0,
             "region": [x0 + 1, 19.5, x1 - 1, 30.5]}]
    return make_sim(["growth"], width=x1 + 30, height=50, walls=walls, populations=pops,
                    parameters={"growth_speed": 3, "max_compression": 0.1,
                                "compression_transmission": transmission, **parameters})


def test_cells_under_a_squeezed_chain_stop_growing():
    """A row jammed end to end in a slot (the first growth tick already overfills it:
    12 units into 2 units of room).  With the chain pressure every cell then waits,
    though its own contacts are shallower than max_compression, and the overlap
    relaxes (measured 0.057 cell widths); reading only its own contacts
    (transmission 0) each cell grows once more and the row stays squeezed (0.27)."""
    final, grown = {}, {}
    for transmission in (0.0, 0.9):
        sim = squeezed_row(transmission)
        p = sim.params
        held = 0
        for _ in range(40):
            sim.run(2)  # the next step is a growth tick
            ra, rb, depth = sim.world.contacts()
            touching, deepest = contact_pressure(sim.cells.n, ra, rb, depth)
            before = sim.cells.elongation.copy()
            sim.step()
            shallow = (deepest <= p.max_compression * 2 * p.width) & (
                touching < p.max_overlap)
            held += int(np.count_nonzero(shallow & (sim.cells.elongation == before)))
        final[transmission] = sample_metrics(sim)["overlap_max"]
        grown[transmission] = int(sim.cells.elongation.sum())
        if transmission:
            assert held > 0
    assert grown[0.9] == 12 < grown[0.0]
    assert final[0.9] < 0.1 < final[0.0]


def _worst_overlap(sim, iterations: int) -> float:
    worst = 0.0
    for _ in range(iterations):
        sim.step()
        worst = max(worst, sample_metrics(sim)["overlap_max"])
    return worst


def test_the_default_guard_holds_a_squeezed_row_that_the_count_never_stops():
    """Why the guard stays on (at its default of 2 cell widths of chain pressure, where
    it blocks 0.2 % of the growth the count allows in the reference pipe): a row
    squeezed end to end touches 2 shapes per cell, so the paper's count never stops
    it.  Measured: 0.26 cell widths of overlap and 24 units grown with the default
    guard (0.49 and 36 at 3 cell widths); 1.72 and 352 units without it."""
    default = Parameters().max_compression
    assert default == 2.0
    held = squeezed_row(0.9, max_compression=default)
    assert held.params.compression_guard
    assert _worst_overlap(held, 120) < 0.6
    assert int(held.cells.elongation.sum()) < 60
    free = squeezed_row(0.9, max_compression=default, compression_guard=False)
    assert _worst_overlap(free, 120) > 1.0
    assert int(free.cells.elongation.sum()) > 200


def test_the_guard_holds_a_squeezed_row_of_flat_ended_cells_too():
    """The same row with flat ends (``end_rounding`` 0.6) and the guard at 1.5 cell
    widths, the setting the docs give flat ends in a closed space.  The guard still
    holds the growth (measured: 32 units grown, 387 without it), but the jammed flat
    faces do not settle as the round ends do: over 240 iterations the deepest contact
    keeps moving between 0.3 and 0.75 cell widths (median 0.45 after iteration 120;
    capsules settle at 0.16).  At the capsule's default guard of 2 it reaches 1.07; 30
    solver iterations make it worse (1.44, and the guard no longer holds: 178 units); 4
    substeps settle it at 0.35.  A limit of pymunk 7's polygon contacts in a jam, and
    one reason flat ends are not the default (docs/model.md, section 7, item 2)."""
    held = squeezed_row(0.9, max_compression=1.5, end_rounding=0.6)
    assert _worst_overlap(held, 240) < 1.0
    assert int(held.cells.elongation.sum()) < 60
    free = squeezed_row(0.9, compression_guard=False, end_rounding=0.6)
    assert _worst_overlap(free, 120) > 1.0
    assert int(free.cells.elongation.sum()) > 200


def test_the_direct_kernel_gives_the_same_sums_as_the_scipy_product(monkeypatch):
    """chain_pressure builds the CSR arrays itself and calls scipy's product kernel
    (cheaper in a small colony); the result is bit-identical to the public
    ``csr_matrix @ vector`` path it falls back to, here on random contact graphs with
    wall contacts and a cell touching two walls."""
    import conjugation_env.sim.pressure as pressure

    rng = np.random.default_rng(5)
    for n in (3, 40, 700):
        m = 4 * n
        ra = rng.integers(-1, n, m)
        rb = rng.integers(0, n, m)
        keep = ra != rb
        ra, rb = ra[keep], rb[keep]
        pairs = {(min(a, b), max(a, b)) for a, b in zip(ra.tolist(), rb.tolist(),
                                                         strict=True) if a >= 0}
        walls = [(-1, int(b)) for a, b in zip(ra.tolist(), rb.tolist(), strict=True)
                 if a < 0]
        edges = sorted(pairs) + walls + [(-1, 0), (-1, 0)]
        ra = np.array([a for a, _ in edges])
        rb = np.array([b for _, b in edges])
        depth = rng.uniform(0.0, 2.0, len(edges))
        fast = pressure.chain_pressure(n, ra, rb, depth, 0.1, 0.9)
        monkeypatch.setattr(pressure, "_csr_matvec", None)
        slow = pressure.chain_pressure(n, ra, rb, depth, 0.1, 0.9)
        monkeypatch.undo()
        assert np.array_equal(fast, slow)


@pytest.mark.parametrize("slop", [Parameters().collision_slop, 0.02])
def test_a_grown_colony_rests_its_contacts_at_the_collision_slop(slop):
    """The contact solver corrects only overlap beyond ``collision_slop``: in a colony
    grown from 6 cells to about 75 on an open surface the median contact rests at the
    slop (a smaller slop packs them shallower); the pressed ones go deeper."""
    pop = [{"role": "recipient", "count": 6, "region": [80, 80, 120, 120]}]
    sim = make_sim(("growth", "division"), seed=1, populations=pop, width=300, height=300,
                   parameters={"collision_slop": slop})
    assert sim.world.space.collision_slop == slop
    sim.run(2010)
    depth = sim.world.contacts()[2]
    assert sim.cells.n > 50 and len(depth) > 80
    assert abs(np.median(depth) - slop) < 0.1 * slop
    assert np.mean(np.abs(depth - slop) < 0.1 * slop) > 0.3
    assert np.percentile(depth, 90) > 5 * slop


def test_the_default_slop_is_pymunks_own():
    import pymunk

    assert Parameters().collision_slop == pymunk.Space().collision_slop
    with pytest.raises(ParameterError, match=r"collision_slop=-0\.1: expected .*\[0, 1\]"):
        Parameters(collision_slop=-0.1)
