"""The physics view of the cell rows: a pymunk 7 space of rounded rods.

Each living cell is one dynamic body carrying one shape: by default a
``Segment`` of radius ``width`` (a capsule); with ``end_rounding`` below 1 a
``Poly`` of the inner rectangle with corner radius ``end_rounding * width`` (a
flat-ended rounded rectangle of the same width and length).  Its body-local
frame has the rod's centre at the origin and its axis along +x, so a pilus
anchored at (0, 0) is anchored at the cell centre.  Mass follows a constant
density (``Parameters.cell_density``).

Body rows are kept in pymunk's native body order, so bulk reads and writes
with :mod:`pymunk.batch` map one-to-one onto the cell rows; removals use the
same swap-with-last rule as pymunk, and the order is verified against the
body ids after every change (falling back to a full reorder if it ever
differs).
"""

from __future__ import annotations

import functools
import operator

import numpy as np
import pymunk
import pymunk.batch as batch
from pymunk._chipmunk import lib as _lib

from .params import Parameters, rod_area
from .pressure import contact_pressure
from .scene import Scene

__all__ = ["World", "CELL_FILTER", "WALL_FILTER", "CELLS_ONLY"]

#: Collision categories: cells and walls (columns included) collide with
#: everything; a query with :data:`CELLS_ONLY` sees cells, never a wall.
CELL_CATEGORY, WALL_CATEGORY = 0b10, 0b01
CELL_FILTER = pymunk.ShapeFilter(categories=CELL_CATEGORY)
WALL_FILTER = pymunk.ShapeFilter(categories=WALL_CATEGORY)
CELLS_ONLY = pymunk.ShapeFilter(mask=CELL_CATEGORY)

BF = batch.BodyFields
AF = batch.ArbiterFields
_READ = BF.BODY_ID | BF.POSITION | BF.ANGLE | BF.VELOCITY | BF.ANGULAR_VELOCITY
_ARB = AF.BODY_A_ID | AF.BODY_B_ID | AF.DISTANCE_1 | AF.DISTANCE_2 | AF.CONTACT_COUNT


class World:
    """A pymunk space with the scene's walls and one body per cell row."""

    def __init__(self, params: Parameters, scene: Scene) -> None:
        self.params = params
        self.scene = scene
        self._density = params.cell_density
        #: Multiplier of every cell's moment of inertia (``rotational_inertia``).
        self._inertia = params.rotational_inertia
        #: Corner radius of the outline (lattice units); ``width``: a capsule (a
        #: ``Segment``), below it a rounded rectangle (a ``Poly`` with that radius).
        self._corner = params.end_rounding * params.width
        self.space = pymunk.Space()
        self.space.iterations = params.iterations
        self.space.collision_slop = params.collision_slop
        self.space.damping = params.damping
        self.space.solver_mode = (pymunk.SolverMode.AUTO if params.solver_mode == "auto"
                                  else pymunk.SolverMode.BASELINE)
        self.static_id = self.space.static_body.id
        self.walls: list[pymunk.Shape] = []
        # pymunk multiplies the two shapes' frictions: a wall shape gets the share
        # that makes a cell-wall contact's coefficient wall_friction
        wall_share = (params.wall_friction / params.bac_friction if params.bac_friction
                      else 0.0)
        for w in scene.walls:
            s = pymunk.Segment(self.space.static_body, w.a, w.b, w.radius)
            s.friction = wall_share
            s.filter = WALL_FILTER
            self.walls.append(s)
        for o in scene.obstacles:
            s = pymunk.Circle(self.space.static_body, o.radius, o.center)
            s.friction = wall_share
            s.filter = WALL_FILTER
            self.walls.append(s)
        if self.walls:
            self.space.add(*self.walls)
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Shape] = []
        self.body_ids = np.zeros(0, dtype=np.uintp)
        self._ids_list: list[int] = []
        self._buf = batch.Buffer()
        self._arb_buf = batch.Buffer()
        layout = batch.get_body_layout(_READ)
        self._stride = layout.float_stride
        self._col = {f: layout[f][0] for f in (BF.POSITION, BF.ANGLE, BF.VELOCITY,
                                                BF.ANGULAR_VELOCITY)}
        alay = batch.get_arbiter_layout(_ARB)
        self._arb_int_stride, self._arb_float_stride = alay.int_stride, alay.float_stride
        self._arb_cols = (alay[AF.BODY_A_ID][0], alay[AF.BODY_B_ID][0],
                          alay[AF.CONTACT_COUNT][0], alay[AF.DISTANCE_1][0],
                          alay[AF.DISTANCE_2][0])
        self._state: np.ndarray | None = None
        self._layouts: dict[batch.BodyFields, tuple[batch.Layout, np.ndarray]] = {}
        self._order_checked = True
        self._sorted: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_rows(cls, params: Parameters, scene: Scene, total_lengths: np.ndarray,
                  positions: np.ndarray, angles: np.ndarray, velocities: np.ndarray,
                  angular_velocities: np.ndarray, cell_ids: np.ndarray,
                  pili: np.ndarray) -> tuple[World, list[pymunk.DampedSpring]]:
        """A fresh space with one body per row (in order) and a pilus per row pair.

        ``pili`` is ``(k, 2)`` row indices.  Returns the world and its springs.
        """
        world = cls(params, scene)
        for k in range(len(total_lengths)):
            world.add_cell(float(positions[k, 0]), float(positions[k, 1]), float(angles[k]),
                           float(total_lengths[k]),
                           (float(velocities[k, 0]), float(velocities[k, 1])),
                           float(angular_velocities[k]), cid=int(cell_ids[k]))
        world.state()
        springs = [world.add_pilus(int(a), int(b)) for a, b in pili]
        return world, springs

    # --- shapes -----------------------------------------------------------
    def rod_mass(self, total_length: float) -> float:
        """Mass of a rod of tip-to-tip ``total_length`` at the cell density."""
        return self._density * rod_area(self.params.width, total_length,
                                        self.params.end_rounding)

    def add_cell(self, x: float, y: float, angle: float, total_length: float,
                 velocity: tuple[float, float] = (0.0, 0.0),
                 angular_velocity: float = 0.0, cid: int = -1) -> None:
        """Append a body for a new last row (``cid``: the cell id it carries)."""
        body = pymunk.Body()
        body.cid = cid
        body.position = (x, y)
        body.angle = angle
        body.velocity = velocity
        body.angular_velocity = angular_velocity
        shape = self._outline(body, total_length)
        shape.mass = self.rod_mass(total_length)
        shape.friction = self.params.bac_friction
        shape.filter = CELL_FILTER
        self.space.add(body, shape)
        if self._inertia != 1.0:  # the space has summed the shape's mass into the body
            body.moment = self._inertia * body.moment
        self.bodies.append(body)
        self.shapes.append(shape)
        self._ids_list.append(body.id)
        self._changed()

    def _rounded(self) -> bool:
        return self._corner < self.params.width

    def _corners(self, total_length: float) -> list[tuple[float, float]]:
        """The inner rectangle of a rounded-rectangle outline (body coordinates)."""
        hx = 0.5 * total_length - self._corner
        hy = self.params.width - self._corner
        return [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]

    def _outline(self, body: pymunk.Body, total_length: float) -> pymunk.Shape:
        """The cell's shape: a capsule (``Segment``) or a rounded rectangle (``Poly``)."""
        if self._rounded():
            return pymunk.Poly(body, self._corners(total_length), radius=self._corner)
        half = 0.5 * total_length - self.params.width
        return pymunk.Segment(body, (-half, 0.0), (half, 0.0), self.params.width)

    def set_lengths(self, rows: np.ndarray, total_lengths: np.ndarray) -> None:
        """Resize rods in place (springs stay attached); mass follows the area.

        pymunk has no bulk shape API, so this is one loop over the resized
        cells, calling Chipmunk directly (``cpSegmentShapeSetEndpoints`` is
        what ``Segment.unsafe_set_endpoints`` calls, ``cpPolyShapeSetVertsRaw``
        what ``Poly.unsafe_set_vertices`` does for a rounded rectangle; ``cpShapeSetMass``
        recomputes the body's mass and moment from the new geometry, and the
        moment is then scaled by ``rotational_inertia``).
        """
        lengths = np.asarray(total_lengths, dtype=float)
        mass = self._density * rod_area(self.params.width, lengths, self.params.end_rounding)
        if self._rounded():  # the inner rectangle (what ``Poly.unsafe_set_vertices`` calls)
            set_verts, corners = _lib.cpPolyShapeSetVertsRaw, self._corners

            def resize(cp: object, length: float) -> None:
                set_verts(cp, 4, corners(length))
        else:  # the axis segment
            set_ends, w = _lib.cpSegmentShapeSetEndpoints, self.params.width

            def resize(cp: object, length: float) -> None:
                h = 0.5 * length - w
                set_ends(cp, (-h, 0.0), (h, 0.0))
        shapes, set_mass = self.shapes, _lib.cpShapeSetMass
        inertia, bodies = self._inertia, self.bodies
        get_moment, set_moment = _lib.cpBodyGetMoment, _lib.cpBodySetMoment
        for row, length, m in zip(np.asarray(rows).tolist(), lengths.tolist(), mass.tolist(),
                                  strict=True):
            cp = shapes[row]._shape
            resize(cp, length)
            set_mass(cp, m)
            if inertia != 1.0:
                cb = bodies[row]._body
                set_moment(cb, inertia * get_moment(cb))

    def remove_row(self, row: int) -> None:
        """Remove the body of ``row``; the last row moves into it (as in pymunk)."""
        body, shape = self.bodies[row], self.shapes[row]
        self.space.remove(body, shape)
        for lst in (self.bodies, self.shapes, self._ids_list):
            last = lst.pop()
            if row < len(lst):
                lst[row] = last
        self._changed()

    def add_pilus(self, row_a: int, row_b: int) -> pymunk.DampedSpring:
        """Join two cell centres with a damped spring (the pilus) and return it."""
        p = self.params
        spring = pymunk.DampedSpring(self.bodies[row_a], self.bodies[row_b], (0.0, 0.0),
                                     (0.0, 0.0), p.spring_rest_length, p.spring_stiffness,
                                     p.spring_damping)
        spring.max_bias = p.spring_bias_coefficient
        self.space.add(spring)
        return spring

    def prime_contacts(self) -> None:
        """Fill a freshly built space's contact list without moving anything.

        A new space knows no contacts until it steps, but pressure and mate
        choice read the contacts of the last step.  This runs one physics
        step of the usual length (``pymunk_steps/substeps``: Chipmunk scales
        the cached contact impulses by the ratio of consecutive steps, so a
        shorter priming step would blow them up at the next one) and then
        writes every body's position, angle and velocities back exactly as
        they were.  The contacts and warm-start impulses it leaves are those
        of a step from the current state.
        """
        fields = _READ & ~BF.BODY_ID
        buf = batch.Buffer()
        batch.get_space_bodies(self.space, fields, buf)
        saved = np.frombuffer(buf.float_buf(), dtype=np.float64).copy()
        self.space.step(self.params.pymunk_steps / self.params.substeps)
        back = batch.Buffer()
        back.set_float_buf(saved)
        batch.set_space_bodies(self.space, fields, back)
        self._state = None

    def invalidate(self) -> None:
        """Forget the cached body records (after writing bodies one by one)."""
        self._state = None

    def _changed(self) -> None:
        self._state = None
        self._order_checked = False
        self._sorted = None

    # --- bulk state -------------------------------------------------------
    def state(self) -> np.ndarray:
        """Body records ``(n, stride)`` in row order (cached until the next change).

        Use :meth:`positions`, :meth:`angles`, :meth:`velocities` for columns.
        """
        if self._state is None:
            buf = self._buf
            buf.clear()
            batch.get_space_bodies(self.space, _READ, buf)
            ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
            rec = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, self._stride)
            n = len(self.bodies)
            if len(ids) == n + 1 and ids[n] == self.static_id:
                ids, rec = ids[:n], rec[:n]
            else:
                keep = ids != self.static_id
                ids, rec = ids[keep], rec[keep]
            if not self._order_checked:
                self.body_ids = np.asarray(self._ids_list, dtype=np.uintp)
                if not np.array_equal(ids, self.body_ids):
                    raise _OrderMismatchError(ids)
                self._order_checked = True
            self._state = rec
        return self._state

    def has_state(self) -> bool:
        """Whether the bulk state is read already (so positions cost nothing more)."""
        return self._state is not None

    def positions(self) -> np.ndarray:
        """Cell centres ``(n, 2)`` (a view)."""
        c = self._col[BF.POSITION]
        return self.state()[:, c:c + 2]

    def angles(self) -> np.ndarray:
        """Cell axis angles ``(n,)`` in radians (a view)."""
        c = self._col[BF.ANGLE]
        return self.state()[:, c]

    def velocities(self) -> np.ndarray:
        """Cell velocities ``(n, 2)`` (a view)."""
        c = self._col[BF.VELOCITY]
        return self.state()[:, c:c + 2]

    def angular_velocities(self) -> np.ndarray:
        """Cell angular velocities ``(n,)`` (a view)."""
        c = self._col[BF.ANGULAR_VELOCITY]
        return self.state()[:, c]

    def _layout(self, fields: batch.BodyFields) -> tuple[batch.Layout, np.ndarray]:
        """pymunk's record layout of ``fields`` and the static body's record under it
        (both read once per field set: the static body never moves)."""
        got = self._layouts.get(fields)
        if got is None:
            layout = batch.get_body_layout(fields)
            buf = batch.Buffer()
            batch.get_space_bodies(self.space, fields, buf)
            rec = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(
                -1, layout.float_stride)
            if len(rec) != len(self.bodies) + 1:
                raise RuntimeError(f"expected {len(self.bodies)} cell bodies and the static "
                                   f"body, pymunk lists {len(rec)}")
            got = self._layouts[fields] = (layout, rec[-1].copy())
        return got

    def _push(self, fields: batch.BodyFields, rec: np.ndarray) -> None:
        """Hand pymunk the records of every body (cells in row order, then the
        static body, as pymunk lists them)."""
        buf = batch.Buffer()
        buf.set_float_buf(rec.ravel())
        batch.set_space_bodies(self.space, fields, buf)
        self._state = None

    def _write(self, fields: batch.BodyFields, values: np.ndarray) -> None:
        """Write ``values`` (rows in order, columns in ``fields``' packing order) to
        every cell body at once; the static body's record is written back unchanged."""
        _, static = self._layout(fields)
        n = len(self.bodies)
        rec = np.empty((n + 1, len(static)))
        rec[:n] = values
        rec[n] = static
        self._push(fields, rec)

    def _write_columns(self, columns: dict[batch.BodyFields, np.ndarray | float]) -> None:
        """Write several body fields of every cell at once: ``columns`` maps each field
        to its values (rows in order; ``(n, 2)`` for a vector field, ``(n,)`` for a
        scalar one, or one number for every cell)."""
        fields = functools.reduce(operator.or_, columns)
        layout, static = self._layout(fields)
        n = len(self.bodies)
        rec = np.empty((n + 1, len(static)))
        for field, values in columns.items():
            start, width = layout[field]
            rec[:n, start:start + width] = (np.reshape(values, (n, width))
                                            if np.ndim(values) else values)
        rec[n] = static
        self._push(fields, rec)

    def set_positions(self, xy: np.ndarray) -> None:
        """Write all cell centres at once (rows in order)."""
        self._write(BF.POSITION, xy)

    def set_velocities(self, v: np.ndarray) -> None:
        """Write all cell velocities at once (rows in order)."""
        self._write(BF.VELOCITY, v)

    def set_forces_and_torques(self, f: np.ndarray, torque: np.ndarray) -> None:
        """Set the force ``(n, 2)`` and the torque ``(n,)`` on every cell for the next
        step (pymunk clears both after it)."""
        self._write_columns({BF.FORCE: f, BF.TORQUE: torque})

    def rod_moment(self, total_length: np.ndarray, mass: np.ndarray | None = None
                   ) -> np.ndarray:
        """Moment of inertia of rods of tip-to-tip ``total_length`` about their centres
        (pymunk's, for the outline's mass, times ``rotational_inertia``: for a rounded
        rectangle pymunk takes the moment of its inner rectangle, ignoring the corner
        radius); ``mass``: the rods' :meth:`rod_mass` when the caller has it already."""
        length = np.asarray(total_length, dtype=float)
        w = self.params.width
        m = self.rod_mass(length) if mass is None else mass
        if self._rounded():
            hx, hy = 0.5 * length - self._corner, w - self._corner
            return self._inertia * m * (hx * hx + hy * hy) / 3.0
        return self._inertia * m * (length * length + 4 * w * w) / 12.0

    def set_poses(self, xy: np.ndarray, angle: np.ndarray) -> None:
        """Write all cell centres and angles at once, and stop every cell."""
        self._write_columns({BF.POSITION: xy, BF.ANGLE: angle, BF.VELOCITY: 0.0,
                             BF.ANGULAR_VELOCITY: 0.0})

    def stop_resting(self, speed: float, arm: float, impulse: float) -> int:
        """Set to exactly 0 every cell velocity component below ``speed``, every
        angular velocity whose speed at ``arm`` from the centre is below it, and every
        cached contact impulse (normal and tangential, the warm start of the next
        step) below ``impulse``; returns how many values were zeroed.

        Bodies are read and written in bulk; the impulses are reached one contact at
        a time (Chipmunk has no bulk access to them), which is why the physics calls
        this every few hundred iterations, not every one.
        """
        zeroed = 0
        if self.bodies:
            v, w = self.velocities(), self.angular_velocities()
            slow_v = (np.abs(v) < speed) & (v != 0.0)
            slow_w = (np.abs(w) * arm < speed) & (w != 0.0)
            zeroed = int(slow_v.sum() + slow_w.sum())
            if zeroed:
                self._write_columns({BF.VELOCITY: np.where(slow_v, 0.0, v),
                                     BF.ANGULAR_VELOCITY: np.where(slow_w, 0.0, w)})
        for arb in self.space._get_arbiters():  # pymunk's walk of the cached arbiters
            contacts = arb.contacts
            for k in range(arb.count):
                c = contacts[k]
                if c.jnAcc != 0.0 and abs(c.jnAcc) < impulse:
                    c.jnAcc = 0.0
                    zeroed += 1
                if c.jtAcc != 0.0 and abs(c.jtAcc) < impulse:
                    c.jtAcc = 0.0
                    zeroed += 1
        return zeroed

    def step(self, substeps: int | None = None, dt: float | None = None) -> None:
        """Advance the physics in ``substeps`` equal pymunk steps (default: the
        parameter ``substeps``) of ``dt`` each (default: one iteration's worth,
        ``pymunk_steps / substeps``)."""
        sub = self.params.substeps if substeps is None else substeps
        dt = self.params.pymunk_steps / sub if dt is None else dt
        for _ in range(sub):
            self.space.step(dt)
        self._state = None

    # --- contacts ---------------------------------------------------------
    def _rows_of(self, ptr: np.ndarray) -> np.ndarray:
        """Map body ids to rows (-1 for walls and anything not a cell)."""
        if self._sorted is None:
            ids = np.asarray(self._ids_list, dtype=np.uintp)
            order = np.argsort(ids, kind="stable")
            self._sorted = (ids[order], order)
        keys, order = self._sorted
        if len(keys) == 0:
            return np.full(len(ptr), -1, dtype=np.intp)
        pos = np.searchsorted(keys, ptr)
        pos = np.minimum(pos, len(keys) - 1)
        return np.where(keys[pos] == ptr, order[pos], -1)

    def contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Current contacts from the last physics step.

        Returns ``(row_a, row_b, depth)``: one entry per touching pair of
        shapes, rows ``-1`` for a wall or column, and ``depth`` the deepest
        penetration of the pair (lattice units, >= 0).  The order of the
        pairs follows pymunk's arbiter cache, which depends on memory
        addresses: sort before any order-dependent use.
        """
        buf = self._arb_buf
        buf.clear()
        batch.get_space_arbiters(self.space, _ARB, buf)
        ints = np.frombuffer(buf.int_buf(), dtype=np.uintp).reshape(-1, self._arb_int_stride)
        flts = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(
            -1, self._arb_float_stride)
        ca, cb, cc, d1, d2 = self._arb_cols
        count = ints[:, cc]
        touching = count > 0
        dist = np.where(count > 1, np.minimum(flts[:, d1], flts[:, d2]), flts[:, d1])
        ra = self._rows_of(ints[touching, ca])
        rb = self._rows_of(ints[touching, cb])
        return ra, rb, np.maximum(-dist[touching], 0.0)

    def touching_cells(self, row: int) -> list[int]:
        """Ids of the cells touching the cell of ``row`` (walls excluded).

        Reads only that body's arbiters: cheaper than :meth:`contacts` when
        a few cells need their mates.
        """
        body = self.bodies[row]
        found: list[int] = []

        def visit(arb: pymunk.Arbiter) -> None:
            if _lib.cpArbiterGetCount(arb._arbiter) > 0:
                a, b = arb.shapes
                other = b.body if a.body is body else a.body
                cid = getattr(other, "cid", -1)
                if cid >= 0:
                    found.append(cid)

        body.each_arbiter(visit)
        return found

    def pressure(self) -> tuple[np.ndarray, np.ndarray]:
        """Per cell row: the number of touching shapes (cells, walls, columns) and
        the deepest penetration among its contacts (lattice units)."""
        return contact_pressure(len(self.bodies), *self.contacts())

    def touching_counts(self) -> np.ndarray:
        """Number of shapes (cells, walls, columns) touching each cell row."""
        return self.pressure()[0]

    # --- whole-state ------------------------------------------------------
    def reset_order_check(self) -> np.ndarray | None:
        """Re-read the body order; return the new row order if it changed."""
        try:
            self.state()
            return None
        except _OrderMismatchError as e:
            index = {int(i): k for k, i in enumerate(self._ids_list)}
            order = np.array([index[int(i)] for i in e.ids], dtype=np.intp)
            self.bodies = [self.bodies[k] for k in order]
            self.shapes = [self.shapes[k] for k in order]
            self._ids_list = [self._ids_list[k] for k in order]
            self._changed()
            self.state()
            return order


class _OrderMismatchError(RuntimeError):
    def __init__(self, ids: np.ndarray) -> None:
        super().__init__("pymunk body order differs from the row order")
        self.ids = ids.copy()

