"""Cell state as arrays (one row per living cell) and the ledger of every cell.

:class:`CellTable` holds the paper's Table 1 attributes of the living cells,
one row per cell, in the same order as pymunk's native body order (the
physics view, see :mod:`conjugation_env.sim.world`).  :class:`Ledger` keeps,
for every cell ever created, its parent, birth, and fate: alive, divided (with
its two daughters) or washed out (when, and with which role).
"""

from __future__ import annotations

import numpy as np

__all__ = ["DONOR", "RECIPIENT", "TRANSCONJUGANT", "ROLE_NAMES", "ALIVE", "DIVIDED",
           "WASHED_OUT", "FATE_NAMES", "NO_PARTNER", "CellTable", "Ledger", "IdMap"]

DONOR, RECIPIENT, TRANSCONJUGANT = 0, 1, 2
ROLE_NAMES = ("donor", "recipient", "transconjugant")
NO_PARTNER = -1
ALIVE, DIVIDED, WASHED_OUT = 0, 1, 2
FATE_NAMES = ("alive", "divided", "washed_out")


class _Columns:
    """Growable structure of arrays; subclasses name their columns in ``SCHEMA``."""

    SCHEMA: dict[str, tuple[np.dtype, object]] = {}

    def __init__(self, capacity: int = 64) -> None:
        self.n = 0
        self._cap = max(int(capacity), 1)
        self._data: dict[str, np.ndarray] = {
            name: np.full(self._shape(name, self._cap), fill, dtype=dtype)
            for name, (dtype, fill) in self.SCHEMA.items()}

    def _shape(self, name: str, cap: int) -> tuple[int, ...]:
        return (cap,)

    def _reserve(self, n: int) -> None:
        if n <= self._cap:
            return
        cap = self._cap
        while cap < n:
            cap *= 2
        for name, (dtype, fill) in self.SCHEMA.items():
            new = np.full(self._shape(name, cap), fill, dtype=dtype)
            new[: self.n] = self._data[name][: self.n]
            self._data[name] = new
        self._cap = cap

    def column(self, name: str) -> np.ndarray:
        """A writable view of one column over the used rows."""
        return self._data[name][: self.n]

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Copies of the used rows of every column, keys prefixed (for snapshots)."""
        return {prefix + k: v[: self.n].copy() for k, v in self._data.items()}

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str) -> None:
        """Replace the contents from :meth:`to_arrays` output."""
        n = len(arrays[prefix + "id"])
        self.n = 0
        self._reserve(n)
        for name, (dtype, _) in self.SCHEMA.items():
            src = np.asarray(arrays[prefix + name])
            if src.shape[0] != n or src.shape[1:] != self._data[name].shape[1:]:
                raise ValueError(f"snapshot column {prefix + name} has shape {src.shape}")
            self._data[name][:n] = src.astype(dtype, copy=False)
        self.n = n


class CellTable(_Columns):
    """Living cells, one row each, rows aligned with pymunk's body order.

    Columns (paper Table 1 plus bookkeeping):
    ``id`` unique cell id; ``strain`` strain index; ``role`` donor 0,
    recipient 1, transconjugant 2; ``plasmid`` carries the plasmid;
    ``partner`` role of the cell the plasmid came from (-1 if none);
    ``conjugating`` joined by a pilus; ``elong_a``/``elong_b`` elongation
    gained at each pole (lattice units); ``age`` iterations since birth;
    ``parent`` id of the mother (-1 for initial cells); ``program`` the
    intracellular program state (one column per species).
    """

    SCHEMA = {
        "id": (np.int64, -1),
        "strain": (np.int16, 0),
        "role": (np.int8, RECIPIENT),
        "plasmid": (np.bool_, False),
        "partner": (np.int8, NO_PARTNER),
        "conjugating": (np.bool_, False),
        "elong_a": (np.int32, 0),
        "elong_b": (np.int32, 0),
        "age": (np.int64, 0),
        "parent": (np.int64, -1),
        "program": (np.float64, 0.0),
    }

    def __init__(self, n_species: int, capacity: int = 64) -> None:
        self.n_species = int(n_species)
        super().__init__(capacity)

    def _shape(self, name: str, cap: int) -> tuple[int, ...]:
        return (cap, self.n_species) if name == "program" else (cap,)

    # Column views (used rows only). -----------------------------------
    id = property(lambda self: self._data["id"][: self.n])
    strain = property(lambda self: self._data["strain"][: self.n])
    role = property(lambda self: self._data["role"][: self.n])
    plasmid = property(lambda self: self._data["plasmid"][: self.n])
    partner = property(lambda self: self._data["partner"][: self.n])
    conjugating = property(lambda self: self._data["conjugating"][: self.n])
    elong_a = property(lambda self: self._data["elong_a"][: self.n])
    elong_b = property(lambda self: self._data["elong_b"][: self.n])
    age = property(lambda self: self._data["age"][: self.n])
    parent = property(lambda self: self._data["parent"][: self.n])
    program = property(lambda self: self._data["program"][: self.n])

    @property
    def elongation(self) -> np.ndarray:
        """Total elongation gained since birth (lattice units), per row."""
        return self.elong_a + self.elong_b

    def append(self, **values: object) -> int:
        """Add one row (unspecified columns take their defaults); returns its index."""
        self._reserve(self.n + 1)
        row = self.n
        for name, (_, fill) in self.SCHEMA.items():
            self._data[name][row] = values.get(name, fill)
        self.n += 1
        return row

    def append_copies(self, src: np.ndarray) -> np.ndarray:
        """Append copies of rows ``src`` (in order); returns the new rows."""
        k = len(src)
        self._reserve(self.n + k)
        new = np.arange(self.n, self.n + k)
        for arr in self._data.values():
            arr[new] = arr[src]
        self.n += k
        return new

    def copy_row(self, src: int, dst: int) -> None:
        """Overwrite row ``dst`` with row ``src``."""
        for arr in self._data.values():
            arr[dst] = arr[src]

    def swap_remove(self, row: int) -> None:
        """Remove ``row`` by moving the last row into it (pymunk's own order rule)."""
        last = self.n - 1
        if row != last:
            self.copy_row(last, row)
        self.n = last

    def reorder(self, order: np.ndarray) -> None:
        """Permute rows: new row ``k`` is old row ``order[k]``."""
        for arr in self._data.values():
            arr[: self.n] = arr[: self.n][order]


class Ledger(_Columns):
    """Every cell ever created, indexed by cell id.

    ``fate`` is alive 0, divided 1 or washed out 2; ``fate_iteration`` when it
    happened; ``fate_role`` the role at that moment; ``daughter_a``/``daughter_b``
    the ids of the daughters of a divided cell.
    """

    SCHEMA = {
        "id": (np.int64, -1),
        "parent": (np.int64, -1),
        "strain": (np.int16, 0),
        "birth_iteration": (np.int64, 0),
        "fate": (np.int8, ALIVE),
        "fate_iteration": (np.int64, -1),
        "fate_role": (np.int8, -1),
        "daughter_a": (np.int64, -1),
        "daughter_b": (np.int64, -1),
    }

    def new_cell(self, parent: int, strain: int, iteration: int) -> int:
        """Register a new cell; returns its id."""
        return int(self.new_cells(np.array([parent]), np.array([strain]), iteration)[0])

    def new_cells(self, parents: np.ndarray, strains: np.ndarray, iteration: int
                  ) -> np.ndarray:
        """Register one new cell per entry (in order); returns their ids."""
        k = len(parents)
        self._reserve(self.n + k)
        ids = np.arange(self.n, self.n + k)
        d = self._data
        d["id"][ids] = ids
        d["parent"][ids] = parents
        d["strain"][ids] = strains
        d["birth_iteration"][ids] = iteration
        self.n += k
        return ids

    def divided(self, cids: np.ndarray, daughter_a: np.ndarray, daughter_b: np.ndarray,
                roles: np.ndarray, iteration: int) -> None:
        """Record that each of ``cids`` divided into ``daughter_a``/``daughter_b``."""
        self._end(cids, DIVIDED, roles, iteration)
        self._data["daughter_a"][cids] = daughter_a
        self._data["daughter_b"][cids] = daughter_b

    def washed_out(self, cid: int, role: int, iteration: int) -> None:
        """Record that ``cid`` left through an open boundary."""
        self._end(np.array([cid]), WASHED_OUT, role, iteration)

    def _end(self, cids: np.ndarray, fate: int, roles: np.ndarray | int,
             iteration: int) -> None:
        d = self._data
        ended = d["fate"][cids] != ALIVE
        if ended.any():
            cid = int(cids[np.flatnonzero(ended)[0]])
            raise RuntimeError(f"cell {cid} already ended as {FATE_NAMES[d['fate'][cid]]}")
        d["fate"][cids] = fate
        d["fate_role"][cids] = roles
        d["fate_iteration"][cids] = iteration

    def counts(self) -> dict[str, int]:
        """Number of cells ever created by fate, and in total."""
        fate = self.column("fate")
        out = {name: int(np.count_nonzero(fate == k)) for k, name in enumerate(FATE_NAMES)}
        out["created"] = self.n
        return out


class IdMap:
    """The row of each cell id (``-1``: not alive), indexed like an array.

    ``ids[cid]`` and ``ids[array_of_ids]`` read rows, ``ids[cid] = row`` writes;
    :meth:`reserve` grows the map (doubling) so that ids up to ``top`` have a slot.
    """

    def __init__(self, size: int = 64) -> None:
        self.rows = np.full(max(int(size), 1), -1, dtype=np.int64)

    @classmethod
    def of(cls, ids: np.ndarray, size: int) -> IdMap:
        """The map of a table whose row ``k`` holds cell ``ids[k]`` (ids below ``size``)."""
        out = cls(max(64, size))
        out.rows[ids] = np.arange(len(ids))
        return out

    def __getitem__(self, cid):
        return self.rows[cid]

    def __setitem__(self, cid, row) -> None:
        self.rows[cid] = row

    def __len__(self) -> int:
        return len(self.rows)

    def reserve(self, top: int) -> None:
        """Grow (doubling) until cell id ``top`` has a slot."""
        size = len(self.rows)
        if top < size:
            return
        while size <= top:
            size *= 2
        grown = np.full(size, -1, dtype=np.int64)
        grown[: len(self.rows)] = self.rows
        self.rows = grown
