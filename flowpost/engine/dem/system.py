"""The simulated system: bodies, walls, contact classes and the step loop's state.

:class:`System` holds structure-of-arrays state (positions, quaternions, velocities, angular
momenta, forces), the Verlet lists and the sub-contact history, and advances it with
:func:`flowpost.engine.dem._system_kernels.advance`. It is what :func:`flowpost.engine.simulate` and
:func:`flowpost.engine.drop_test` drive; its state round-trips through :meth:`System.state_dict` /
:meth:`System.load_state` for checkpoints (bit-identical continuation).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from flowpost.core import quaternion as quat
from flowpost.core.checks import as_array, as_positive, as_quaternions, check_same_length
from flowpost.io.schema import ENERGY_NAMES

from . import _system_kernels as sk
from ._config import (
    DEFAULT_SKIN,
    GRAVITY,
    Bodies,
    Books,
    Lists,
    Params,
    Props,
    Track,
    Walls,
    Work,
)
from ._contact_kernels import NSLOT, elastic_energy, thread_scratch, wall_elastic_energy
from ._integrate_kernels import lab_omega, quat_to_matrix
from ._neighbour_kernels import body_pair_index, build_pairs, build_wall_pairs, carry_history
from .walls import compile_walls

__all__ = ["ContactParameters", "System", "AdvanceResult", "ENERGY_KEYS", "class_abbreviation"]

#: Systems with fewer bricks than this advance on one thread.
SERIAL_BELOW = 256

#: The energies the engine books, named and ordered as in the run file (flowpost.io.schema).
ENERGY_KEYS = ENERGY_NAMES


@dataclass(frozen=True)
class ContactParameters:
    """One contact class (paper Table 1): kn N/m, en2 (0, 1], kt N/m, mu >= 0."""

    kn: float
    en2: float
    kt: float
    mu: float

    def __post_init__(self):
        for name in ("kn", "kt"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} is {v}; expected a positive stiffness in N/m")
        if not 0.0 < float(self.en2) <= 1.0:
            raise ValueError(f"en2 is {self.en2}; expected in (0, 1]")
        if not (math.isfinite(float(self.mu)) and float(self.mu) >= 0.0):
            raise ValueError(f"mu is {self.mu}; expected >= 0")

    def as_array(self) -> np.ndarray:
        return np.array([self.kn, self.en2, self.kt, self.mu], dtype=np.float64)

    def as_dict(self) -> dict:
        return {"kn": float(self.kn), "en2": float(self.en2), "kt": float(self.kt),
                "mu": float(self.mu)}


#: Table 1 of the paper.
TABLE1_BRICK_SUBSTRATE = ContactParameters(kn=1e5, en2=0.53, kt=0.42e5, mu=0.46)
TABLE1_BRICK_BRICK = ContactParameters(kn=1e5, en2=0.13, kt=0.27e5, mu=0.86)


def class_abbreviation(name: str) -> str:
    """The contact class's part of its energy names: ``bb``, ``bs`` or the class name.

    Examples
    --------
    >>> class_abbreviation("brick_substrate"), class_abbreviation("box")
    ('bs', 'box')
    """
    return {"brick_brick": "bb", "brick_substrate": "bs"}.get(name, name)


@dataclass(frozen=True)
class AdvanceResult:
    steps: int
    unstable: bool
    rebuilds: int
    overflow: int


# The Verlet lists and contact history: the fields of the kernels' group
# flowpost.engine.dem._config.Lists, which says what each holds (short names, as in the kernels; a
# b... name is of body pairs, a w... name of body-wall pairs). The System keeps them as
# attributes of these names and hands them to the kernels by name.
_LIST_NAMES = Lists._fields
# The history arrays among them are views of the used rows (P or W) of capacity buffers
# (``_buf``), which the step loop reuses across rebuilds and grows only when a list outgrows them;
# their rows beyond the used ones are clean (feature -1, zeros). Checkpoints store the views.
_PAIR_HISTORY = ("feat", "slot", "cnt", "feat2", "slot2", "cnt2")
_WALL_HISTORY = ("wfeat", "wslot", "wcnt", "wfeat2", "wslot2", "wcnt2")
_STATE_NAMES = ("pos", "vel", "angmom", "quat", "rot", "omg", "force", "torque", "xref", "rref",
                "diss", "seg", "wactive")


class System:
    """Bricks, walls and contact history, advanced by velocity Verlet.

    Parameters
    ----------
    shapes : sequence of :class:`flowpost.engine.dem.shapes.Shape`
    species : (N,) array_like of int
        Shape index of each brick.
    position : (N, 3) array_like of float, m
    orientation : (N, 4) array_like of float
        Unit quaternions (w, x, y, z), body -> lab.
    velocity, angular_velocity : (N, 3) array_like of float, m/s and rad/s (lab)
    walls : sequence of Plane, Rectangle or TriangleMesh
        Each touches the bricks with the contact class its ``contact`` names.
    brick_brick, brick_substrate : ContactParameters
    dt : float, s
    skin : float, m
        Verlet skin (lists rebuilt when a body has moved ``skin / 2``).
    segment_edges : (S + 1,) array_like of float, m, optional
        Equal-width X segments for the dissipation map (Fig. 9b).
    wall_contacts : mapping of str to ContactParameters, optional
        Wall contact classes besides ``brick_substrate`` (e.g. ``{"box": ...}``); their
        dissipation is booked as ``dissipated_<name>_normal`` / ``_tangential``.
    """

    def __init__(self, shapes, species, position, orientation, velocity, angular_velocity,
                 walls, brick_brick, brick_substrate, dt, skin=DEFAULT_SKIN,
                 segment_edges=None, gravity=GRAVITY, wall_contacts=None):
        pos = as_array(position, "position", shape=(None, 3))
        n = len(pos)
        q = as_quaternions(orientation, "orientation")
        vel = as_array(velocity, "velocity", shape=(None, 3))
        w = as_array(angular_velocity, "angular_velocity", shape=(None, 3))
        species = as_array(species, "species", shape=(None,), dtype=np.int64)
        check_same_length(position=pos, orientation=q, velocity=vel, angular_velocity=w,
                          species=species)
        if n and (species.min() < 0 or species.max() >= len(shapes)):
            raise ValueError(f"species has values {species.min()}..{species.max()}; expected "
                             f"indices into {len(shapes)} shape(s)")
        self.shapes = list(shapes)
        self.dt = as_positive(dt, "dt")
        self.skin = as_positive(skin, "skin")
        self.gravity = np.asarray(gravity, dtype=np.float64)
        self.brick_brick = brick_brick
        self.brick_substrate = brick_substrate
        self.wall_contacts = dict(wall_contacts or {})
        for name in self.wall_contacts:
            if name in ("brick_brick", "brick_substrate"):
                raise ValueError(f"wall_contacts names {name!r}; expected classes besides "
                                 "brick_brick and brick_substrate")
        self.wall_classes = ("brick_substrate", *self.wall_contacts)
        self.walls = list(walls)
        self.species = species
        self.half = np.array([s.half_extents for s in self.shapes], dtype=np.float64)
        self.rad = np.array([s.sweep_radius for s in self.shapes], dtype=np.float64)
        self.mass = np.array([self.shapes[s].mass for s in species], dtype=np.float64)
        self.invm = 1.0 / self.mass
        inertia = np.array([self.shapes[s].principal_inertia for s in species]).reshape(n, 3)
        self.inertia = np.ascontiguousarray(inertia)
        self.invI = 1.0 / self.inertia
        self.brad = np.array([self.shapes[s].bounding_radius for s in species])
        self.bcore = np.ascontiguousarray(self.half[species]).reshape(n, 3)
        self.bsweep = np.ascontiguousarray(self.rad[species]).reshape(n)
        self.bext = self.bcore + self.bsweep[:, None]
        self.vmax_step = 0.5 * min(float(2 * (s.half_extents.min() + s.sweep_radius))
                                   for s in self.shapes) if self.shapes else 1.0
        wa = compile_walls(self.walls)
        self.wall_arrays = wa
        wall_class = []
        for k, wl in enumerate(self.walls):
            c = getattr(wl, "contact", "brick_substrate")
            if c not in self.wall_classes:
                raise ValueError(f"walls[{k}] ({getattr(wl, 'name', '')}) has contact {c!r}; "
                                 f"expected one of {', '.join(self.wall_classes)}")
            wall_class.append(self.wall_classes.index(c))
        self.wclass = np.asarray(wall_class, dtype=np.int64)[wa.owner] if len(wa.owner) \
            else np.zeros(0, dtype=np.int64)
        self.remove_at = np.array([getattr(wl, "remove_at", math.inf) for wl in self.walls])
        if segment_edges is None:
            self.seg_x0, self.seg_w, nseg = 0.0, 1.0, 0
            self.segment_edges = None
        else:
            e = as_array(segment_edges, "segment_edges", shape=(None,), min_rows=2)
            widths = np.diff(e)
            if np.any(widths <= 0) or not np.allclose(widths, widths[0], rtol=1e-9):
                raise ValueError("segment_edges must be increasing with equal widths")
            self.seg_x0, self.seg_w, nseg = float(e[0]), float(widths[0]), len(e) - 1
            self.segment_edges = e
        self.pos = pos.copy()
        self.quat = quat.normalise(q) if n else q.copy()
        self.vel = vel.copy()
        self.rot = np.zeros((n, 3, 3))
        for b in range(n):
            quat_to_matrix(*self.quat[b], self.rot[b])
        # Angular momentum L = R I R^T omega.
        wb = np.einsum("bji,bj->bi", self.rot, w) * self.inertia
        self.angmom = np.ascontiguousarray(np.einsum("bij,bj->bi", self.rot, wb))
        self.omg = np.zeros((n, 3))
        for b in range(n):
            lab_omega(self.rot[b], self.angmom[b], self.invI[b], self.omg[b])
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self.xref = self.pos.copy()
        self.rref = self.rot.copy()
        self.disp2 = np.zeros(n)
        self.diss = np.zeros(2 + 2 * len(self.wall_classes))
        self.seg = np.zeros((nseg, 4))
        self.wactive = np.ones(len(wa.wtype), dtype=np.bool_)
        self.step = 0
        self.time = 0.0
        self.overflow = 0
        self.rebuilds = 0
        # The step loop's buffers (flowpost.engine.dem._system_kernels): the work buffers (the fields
        # of flowpost.engine.dem._config.Work: per body pair forces, energy increments, overflow
        # flags, distance bounds; per body-wall pair the first three) are made to size by the
        # first advance; the scratch has a row for each thread Numba may run.
        pf, pe, ovf = sk.new_work(0)
        wpf, wpe, wovf = sk.new_work(0)
        self._work = {"pf": pf, "pe": pe, "ovf": ovf, "gap": np.zeros(0), "wpf": wpf,
                      "wpe": wpe, "wovf": wovf}
        self._moved = np.zeros(n)
        # True only between the chunks of one advance (forces computed, not yet kicked)
        self._pending = False
        self._scratch = thread_scratch(numba.config.NUMBA_NUM_THREADS)
        self._apply_wall_removal()
        self._build_lists()
        sk.initial_forces(self._params(), self._bodies(), self._props(), self._walls(),
                          Lists(**{k: getattr(self, k) for k in _LIST_NAMES}), self._scratch)
        self._swap()
        self.diss[:] = 0.0

    # -- lists -------------------------------------------------------------------------------
    def _build_lists(self):
        n = len(self.pos)
        wa = self.wall_arrays
        self.pairs = build_pairs(self.pos, self.brad, self.skin, self.rot, self.bext)
        self.boff, self.bent = body_pair_index(self.pairs, n)
        self.wpairs, self.woff = build_wall_pairs(self.pos, self.brad, self.skin, wa.wtype,
                                                  wa.wdata, self.wactive, wa.lo, wa.hi)
        # New buffers, not the old ones: the history to carry may be in them.
        pc, wc = sk.capacity(len(self.pairs)), sk.capacity(len(self.wpairs))
        self._buf = dict(zip(_PAIR_HISTORY, sk.new_slots(pc) + sk.new_slots(pc), strict=True))
        self._buf.update(zip(_WALL_HISTORY, sk.new_slots(wc) + sk.new_slots(wc), strict=True))
        self._expose()
        self.xref[:] = self.pos
        self.rref[:] = self.rot

    def _expose(self):
        """The history attributes as views of the used rows of their buffers."""
        P, W = len(self.pairs), len(self.wpairs)
        for k in _PAIR_HISTORY:
            setattr(self, k, self._buf[k][:P])
        for k in _WALL_HISTORY:
            setattr(self, k, self._buf[k][:W])

    def _lists(self):
        """The lists and history as the kernels take them (the history's whole buffers)."""
        return Lists(**{k: self._buf[k] if k in self._buf else getattr(self, k)
                        for k in _LIST_NAMES})

    # The kernels' other argument groups (flowpost.engine.dem._config), made afresh at each call
    # from the attributes (which a checkpoint's load replaces).
    def _params(self):
        return Params(dt=self.dt, gravity=self.gravity, skin=self.skin,
                      vmax_step=self.vmax_step, prm_bb=self.brick_brick.as_array(),
                      prm_w=self.wall_parameters())

    def _bodies(self):
        return Bodies(pos=self.pos, vel=self.vel, angmom=self.angmom, quat=self.quat,
                      rot=self.rot, omg=self.omg, force=self.force, torque=self.torque)

    def _props(self):
        return Props(mass=self.mass, invm=self.invm, invI=self.invI, species=self.species,
                     half=self.half, rad=self.rad, brad=self.brad, bcore=self.bcore,
                     bsweep=self.bsweep, bext=self.bext)

    def _walls(self):
        wa = self.wall_arrays
        return Walls(wtype=wa.wtype, wdata=wa.wdata, wactive=self.wactive, wclass=self.wclass,
                     lo=wa.lo, hi=wa.hi)

    def rebuild_lists(self):
        """Rebuild the Verlet lists now from the current positions, carrying the contact
        history (what a step does when a body has moved ``skin / 2``)."""
        old = (self.pairs, self.feat, self.slot, self.cnt, self.wpairs, self.wfeat, self.wslot,
               self.wcnt)
        self._build_lists()
        self._carry(*old)

    def restore_history(self, pairs, feat, slot, cnt, wpairs, wfeat, wslot, wcnt):
        """Rebuild the lists and fill them with a saved contact history.

        ``pairs (P, 2)`` / ``wpairs (Q, 2)`` (body, kernel element) sorted, with their
        ``feat``, ``slot`` and ``cnt`` rows. The wall list is built with every wall present, so
        that the contacts of a wall removed at this instant stay in it and are closed by the
        next step (their stored energy booked as dissipation), as a removal during a run is.
        """
        self.wactive[:] = True
        self._build_lists()
        self._carry(pairs, feat, slot, cnt, wpairs, wfeat, wslot, wcnt)
        self._apply_wall_removal()

    def _carry(self, pairs, feat, slot, cnt, wpairs, wfeat, wslot, wcnt):
        """History of sorted body pairs and body-element pairs into the current lists."""
        carry_history(pairs, feat, slot, cnt, self.pairs, self.feat, self.slot, self.cnt,
                      len(self.pos))
        carry_history(wpairs, wfeat, wslot, wcnt, self.wpairs, self.wfeat, self.wslot,
                      self.wcnt, len(self.wall_arrays.wtype))
        self.disp2[:] = 0.0

    def wall_parameters(self) -> np.ndarray:
        """(C, 4) parameters of the wall contact classes, in the order of ``wall_classes``."""
        rows = [self.brick_substrate] + [self.wall_contacts[k] for k in self.wall_classes[1:]]
        return np.ascontiguousarray([c.as_array() for c in rows])

    @property
    def energy_names(self) -> tuple:
        """Names of :meth:`energy`: the run file's ten (docs/schema.md), then two per further wall class."""
        extra = tuple(f"dissipated_{c}_{m}" for c in self.wall_classes[1:]
                      for m in ("normal", "tangential"))
        return ENERGY_KEYS + extra

    def _swap(self):
        b = self._buf
        for a in ("feat", "slot", "cnt", "wfeat", "wslot", "wcnt"):
            b[a], b[a + "2"] = b[a + "2"], b[a]
        self._expose()

    def _apply_wall_removal(self):
        gone = self.remove_at <= self.time + 0.5 * self.dt
        if len(self.wall_arrays.owner):
            self.wactive[:] = ~gone[self.wall_arrays.owner]

    def next_wall_event(self) -> float:
        """Time of the next wall removal after now (``inf`` if none)."""
        later = self.remove_at[self.remove_at > self.time + 0.5 * self.dt]
        return float(later.min()) if len(later) else math.inf

    # -- stepping ----------------------------------------------------------------------------
    def advance(self, nsteps: int) -> AdvanceResult:
        """Advance ``nsteps`` steps (fewer if the run became unstable).

        With an adaptive thread count (:func:`flowpost.engine.dem.threads.governor`) the steps run
        in chunks of about a second, each on the thread count the governor picks;
        any split of the steps gives the same numbers as one call."""
        from .threads import governor

        gov = governor()
        if gov is None or len(self.pos) < SERIAL_BELOW:
            return self._advance(nsteps)
        total = AdvanceResult(0, False, 0, 0)
        left = int(nsteps)
        while left > 0:
            k = gov.threads()
            before = numba.get_num_threads()
            numba.set_num_threads(k)
            t0 = time.perf_counter()
            steps = min(left, gov.chunk_steps())
            try:
                res = self._advance(steps, finish=steps == left)
            finally:
                numba.set_num_threads(before)
            gov.record(k, res.steps, time.perf_counter() - t0)
            total = AdvanceResult(total.steps + res.steps, res.unstable,
                                  total.rebuilds + res.rebuilds, total.overflow + res.overflow)
            left -= res.steps
            if res.unstable or res.steps == 0:
                break
        return total

    def _advance(self, nsteps: int, finish: bool = True) -> AdvanceResult:
        """:meth:`advance` in one kernel call on Numba's current thread count. ``finish=False``
        leaves the last step's forces pending, for the next call to reduce and kick (the state
        is then between two steps: only :meth:`advance` itself does this, between chunks)."""
        threads = numba.get_num_threads()
        # Small systems run faster on one thread: a parallel launch costs more than their work.
        if len(self.pos) < SERIAL_BELOW:
            numba.set_num_threads(1)
        try:
            out = sk.advance(
                int(nsteps), self._pending, bool(finish), self._params(), self._bodies(),
                self._props(), self._walls(),
                Track(xref=self.xref, rref=self.rref, disp2=self.disp2, moved=self._moved),
                Books(diss=self.diss, seg=self.seg, seg_x0=self.seg_x0, seg_w=self.seg_w),
                self._lists(), Work(**self._work), self._scratch)
        finally:
            numba.set_num_threads(threads)
        done, status, rebuilds, overflow, lists, work, pending = out
        for k, v in lists._asdict().items():
            if k in self._buf:
                self._buf[k] = v
            else:
                setattr(self, k, v)
        self._work = work._asdict()
        self._pending = bool(pending)
        self._expose()
        self.step += int(done)
        self.time = self.step * self.dt
        self.rebuilds += int(rebuilds)
        self.overflow += int(overflow)
        # A removed wall keeps its pairs until the next rebuild, so that its contacts are closed
        # (their elastic energy accounted) on the next step.
        self._apply_wall_removal()
        return AdvanceResult(int(done), status == 2, int(rebuilds), int(overflow))

    # -- observables -------------------------------------------------------------------------
    def energy(self) -> dict:
        """Energies, J (the names of :attr:`energy_names`); potential relative to y = 0."""
        m = self.mass
        v = self.vel
        e = {
            "potential": float(-np.sum(m * (self.pos @ self.gravity))),
            "kinetic_x": float(0.5 * np.sum(m * v[:, 0] ** 2)),
            "kinetic_y": float(0.5 * np.sum(m * v[:, 1] ** 2)),
            "kinetic_z": float(0.5 * np.sum(m * v[:, 2] ** 2)),
            "kinetic_rotation": float(0.5 * np.sum(self.omg * self.angmom)),
            "elastic": float(elastic_energy(self.cnt, self.slot, self.brick_brick.as_array())
                             + wall_elastic_energy(self.wcnt, self.wslot, self.wpairs,
                                                   self.wclass, self.wall_parameters()).sum()),
            "dissipated_bs_normal": float(self.diss[0]),
            "dissipated_bs_tangential": float(self.diss[1]),
            "dissipated_bb_normal": float(self.diss[2]),
            "dissipated_bb_tangential": float(self.diss[3]),
        }
        for k, c in enumerate(self.wall_classes[1:]):
            e[f"dissipated_{c}_normal"] = float(self.diss[4 + 2 * k])
            e[f"dissipated_{c}_tangential"] = float(self.diss[5 + 2 * k])
        return e

    def total_energy(self) -> float:
        return float(sum(self.energy().values()))

    @property
    def angular_velocity(self) -> np.ndarray:
        """(N, 3) lab-frame angular velocity, rad/s."""
        return self.omg.copy()

    def n_contacts(self) -> tuple[int, int]:
        """Active sub-contacts (brick-brick, brick-substrate)."""
        return int(self.cnt.sum()), int(self.wcnt.sum())

    # -- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything needed to continue bit-identically (arrays and counters)."""
        d = {k: np.array(getattr(self, k)) for k in _STATE_NAMES + _LIST_NAMES}
        d["counters"] = np.array([self.step, self.overflow, self.rebuilds], dtype=np.int64)
        return d

    def load_state(self, d) -> None:
        for k in _STATE_NAMES + _LIST_NAMES:
            cur = getattr(self, k)
            arr = np.ascontiguousarray(d[k]).astype(np.asarray(cur).dtype, copy=True)
            if k not in _LIST_NAMES and arr.shape != np.shape(cur):
                raise ValueError(f"checkpoint field {k} has shape {arr.shape}; expected "
                                 f"{np.shape(cur)} (a checkpoint of a different scenario?)")
            setattr(self, k, arr)
        if self.slot.shape[1:] != (sk.K, NSLOT):
            raise ValueError("checkpoint history has an unexpected layout")
        # The loaded arrays become the buffers (exactly as long as the lists; the loop makes
        # larger ones when a list grows).
        self._buf = {k: getattr(self, k) for k in _PAIR_HISTORY + _WALL_HISTORY}
        self._expose()
        self.step, self.overflow, self.rebuilds = (int(x) for x in d["counters"])
        self.time = self.step * self.dt
