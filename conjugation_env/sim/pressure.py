"""Pressure on each cell, read from the contacts of the last physics step.

Two rules decide whether a cell may elongate at a growth tick (see
:mod:`.growth`):

* the paper's: a cell touching ``max_overlap`` shapes or more (cells, walls,
  columns) waits;
* the compression guard (not in the paper): a cell whose *chain pressure*
  (:func:`chain_pressure`) exceeds ``max_compression`` cell widths waits.

The chain pressure of a cell is the overlap its own contacts hold beyond the
contact solver's slop, plus ``compression_transmission`` times the mean chain
pressure of the cells touching it.  Why it has to travel along the contacts:
pymunk corrects overlaps with pseudo-velocities, a few Gauss-Seidel sweeps
per step, and does not transmit a push through a long chain of rods within a
step.  In a row of rods pushed end to end (a row against a wall, a packed box,
the middle of a channel) the overlap that growth adds along the whole chain
is spread thinly over many contacts, or piles up far from the cells doing the
pushing; a guard reading each cell's own deepest contact lets every cell grow
on (each contact stays shallow) until the stored overlap buckles the row or
pushes a cell into a wall.  Summed along the chain, the same thin overlaps add
up and stop the cells that feed them.

Why the overlap beyond the slop measures pressure: growth ticks are
``growth_speed`` iterations apart, and in a colony that can expand the solver
relaxes every contact back to its slop (``Space.collision_slop``, 0.1 lattice
units) well within that time (the plain scene: no contact deeper than 0.106
units at any growth tick over 300 minutes).  Overlap still held at a growth
tick is compression the cells around it cannot relieve.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

try:  # scipy's CSR product kernel (what ``csr_matrix @ vector`` calls)
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a scipy without it: the public operator
    _csr_matvec = None

__all__ = ["contact_pressure", "chain_pressure", "chain_reach"]

#: The chain sum is cut where the weight of the remaining terms falls below this.
CHAIN_TAIL = 0.01


def contact_pressure(n: int, row_a: np.ndarray, row_b: np.ndarray, depth: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Per cell row: the number of touching shapes and the deepest penetration.

    ``row_a, row_b, depth`` are :meth:`World.contacts` (rows ``-1`` for walls and
    columns; depth in lattice units).  Both results are independent of the
    order of the pairs.
    """
    count = np.zeros(n, dtype=np.int64)
    deepest = np.zeros(n)
    for rows in (row_a, row_b):
        mine = rows >= 0
        count += np.bincount(rows[mine], minlength=n)
        np.maximum.at(deepest, rows[mine], depth[mine])
    return count, deepest


def chain_reach(transmission: float) -> int:
    """Number of contacts the chain sum follows: the first ``k`` with
    ``transmission**(k + 1) < CHAIN_TAIL`` (0 for ``transmission`` 0)."""
    if transmission <= 0.0:
        return 0
    return max(0, math.ceil(math.log(CHAIN_TAIL) / math.log(transmission)) - 1)


def chain_pressure(n: int, row_a: np.ndarray, row_b: np.ndarray, depth: np.ndarray,
                   slop: float, transmission: float) -> np.ndarray:
    """Compression each cell bears: its own plus what its contact chains pass on.

    Parameters
    ----------
    n:
        Number of cell rows.
    row_a, row_b, depth:
        The contacts (:meth:`World.contacts`: rows ``-1`` for walls and
        columns, depth in lattice units).
    slop:
        Overlap a contact holds at rest (lattice units; pymunk's
        ``collision_slop``).
    transmission:
        Fraction in [0, 1) of the neighbours' mean compression a cell bears.

    Returns
    -------
    ``P`` (lattice units, ``(n,)``): ``P = e + t*W*e + (t*W)**2*e + ...`` up to
    :func:`chain_reach` contacts, where ``e_i`` is the overlap beyond ``slop``
    summed over the contacts of cell ``i`` (cells, walls, columns) and ``W``
    averages over each cell's touching cells.  In a uniformly compressed row
    each cell bears about ``e/(1 - t)``: the overlap of ``1/(1 - t)`` cells'
    contacts.  Pairs are put in a canonical order first, so the result does
    not depend on pymunk's (memory-address dependent) contact order.
    """
    lo, hi = np.minimum(row_a, row_b), np.maximum(row_a, row_b)
    # sort by (lo, hi): one int64 key (cheaper than a lexsort); a cell touching two
    # walls gives two equal keys, and then depth decides too
    key = (lo.astype(np.int64) + 1) * (n + 1) + hi
    order = np.argsort(key, kind="stable")
    ranked = key[order]
    if len(ranked) > 1 and (ranked[1:] == ranked[:-1]).any():
        order = np.lexsort((depth, hi, lo))
    lo, hi = lo[order], hi[order]
    excess = np.maximum(depth[order] - slop, 0.0)
    own = np.zeros(n)
    for rows in (lo, hi):
        mine = rows >= 0
        own += np.bincount(rows[mine], weights=excess[mine], minlength=n)
    reach = chain_reach(transmission)
    cells = lo >= 0
    if reach == 0 or not cells.any() or not own.any():
        return own
    a, b = lo[cells], hi[cells]
    degree = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    rows, cols = np.concatenate([a, b]), np.concatenate([b, a])
    weight = transmission / degree[rows]
    total = own.copy()
    if _csr_matvec is None:
        graph = sp.csr_matrix((weight, (rows, cols)), shape=(n, n))
        graph.sort_indices()
        term = own
        for _ in range(reach):
            term = graph @ term
            total += term
        return total
    # The CSR arrays scipy would build (each cell pair once, so nothing to sum; rows
    # in order, columns sorted within a row) and its product kernel, without the
    # per-call checks that cost more than the product itself in a small colony:
    # the same sums in the same order as ``csr_matrix @ vector``.
    order = np.argsort(rows.astype(np.int64) * n + cols, kind="stable")
    index = np.int32 if n < 2**31 - 1 else np.int64
    indices, data = cols[order].astype(index), weight[order]
    indptr = np.zeros(n + 1, dtype=index)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    term, out = own.copy(), np.empty(n)
    for _ in range(reach):
        out.fill(0.0)
        _csr_matvec(n, n, indptr, indices, data, term, out)
        total += out
        term, out = out, term
    return total
