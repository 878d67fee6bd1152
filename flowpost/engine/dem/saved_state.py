"""Packing states: a system saved with its complete contact history, and placed anywhere.

The paper settles its bricks in a box, moves the box onto the slope and opens it (Sect. 3.3):
settling and release are one continuous simulation. A state file carries a settled system
across that seam. It holds, for every brick, the position, orientation (quaternion and
rotation matrix), velocity, angular momentum and angular velocity, and the force and torque of
the last step; for every touching body pair and body-wall pair, its sub-contacts (feature id,
normal force f_n, tangential force f_t, overlap h, normal, contact point and the edge-edge
flag), which is all that eq. 1 (loading or unloading branch: ``f_n`` against ``e_n^2 k_n h``)
and eq. 2 need; the walls the bricks were settled against (scenario tables, each with its
contact class); the shapes and the contact parameters it was made with; and a free-form
``meta`` record (seed, settling time, command).

:func:`save_state` rebuilds the Verlet lists first (carrying the history), so that a system
made from the file with :func:`system_from_state` builds the very same lists and continues
bit-identically; :meth:`State.placed` moves a state and its walls as one rigid body (the box
"moved to its correct position"), rotating every vector of the history with it.

File format (``numpy.savez_compressed``): the body arrays and ``shapes`` named as
:class:`State`'s fields; ``pairs``/``count`` and ``wall_pairs``/``wall_count`` per touching pair;
the sub-contacts one row each, in pair order, as ``feat``/``slot (M, 12)`` and
``wall_feat``/``wall_slot``; ``walls``, ``contact`` and ``meta`` as JSON strings;
``state_version`` = 1.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
from dataclasses import dataclass, field, replace

import numpy as np

from flowpost.core import quaternion as quat

from ._config import MAX_SUBCONTACTS
from ._contact_kernels import NSLOT, S_C, S_FT, S_N
from .system import System
from .walls import compile_walls, moved_table, wall_table

__all__ = ["State", "StateError", "save_state", "write_state", "read_state", "system_from_state",
           "rotation_about", "STATE_VERSION"]

STATE_VERSION = 1

_BODY = ("species", "position", "orientation", "rotation", "velocity", "angular_momentum",
         "angular_velocity", "force", "torque")
_HISTORY = ("pairs", "feat", "slot", "count", "wall_pairs", "wall_feat", "wall_slot",
            "wall_count")


class StateError(ValueError):
    """A state file is unreadable, of another version, or does not fit the scenario."""


@dataclass(frozen=True)
class State:
    """A saved system (see the module docstring). Arrays are float64 unless said.

    Attributes
    ----------
    species : (N,) ndarray of int
    position : (N, 3) m; orientation : (N, 4) unit quaternions (w, x, y, z), body -> lab
    rotation : (N, 3, 3) rotation matrices of ``orientation``
    velocity : (N, 3) m/s; angular_momentum : (N, 3) kg m^2/s; angular_velocity : (N, 3) rad/s
    force : (N, 3) N; torque : (N, 3) N m (of the last step, lab frame)
    pairs : (P, 2) int, body pairs with sub-contacts, sorted; feat (P, K) int; slot (P, K, 12);
        count (P,) int
    wall_pairs : (Q, 3) int, (body, wall index in ``walls``, element within that wall);
        wall_feat, wall_slot, wall_count likewise
    shapes : (S, 5) outer length, height, width (m, body x, y, z), sweep radius (m) and
        density (kg/m^3) of each species
    walls : tuple of dict
        The walls as scenario tables (type, name, contact and geometry).
    contact : dict
        ``{class name: {"kn", "en2", "kt", "mu"}}`` the state was made with.
    meta : dict
    """

    species: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    angular_momentum: np.ndarray
    angular_velocity: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    pairs: np.ndarray
    feat: np.ndarray
    slot: np.ndarray
    count: np.ndarray
    wall_pairs: np.ndarray
    wall_feat: np.ndarray
    wall_slot: np.ndarray
    wall_count: np.ndarray
    shapes: np.ndarray
    walls: tuple
    contact: dict
    meta: dict = field(default_factory=dict)

    @property
    def n_bricks(self) -> int:
        return len(self.position)

    @property
    def mean_speed(self) -> float:
        """Mean brick speed, m/s."""
        return float(np.linalg.norm(self.velocity, axis=1).mean()) if self.n_bricks else 0.0

    def placed(self, rotation=None, translation=(0.0, 0.0, 0.0)) -> State:
        """The state moved as one rigid body with its walls: ``x -> R x + t``.

        Positions, contact points and wall geometry are moved; orientations, velocities,
        angular momenta and velocities, forces, torques, contact normals and tangential forces
        are rotated. Scalars of the history (f_n, h) do not change.

        Parameters
        ----------
        rotation : (3, 3) array_like of float, optional
            A proper rotation matrix (default the identity); see :func:`rotation_about`.
        translation : (3,) array_like of float, m
        """
        R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-12) \
                or np.linalg.det(R) < 0:
            raise ValueError(f"rotation is {R.tolist()}; expected a proper 3 x 3 rotation matrix")
        t = np.asarray(translation, dtype=np.float64)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ValueError(f"translation is {t.tolist()}; expected three finite numbers (m)")
        qR = quat.from_matrix(R)

        def vec(a):
            return np.ascontiguousarray(a @ R.T)

        return replace(
            self,
            position=vec(self.position) + t,
            orientation=quat.normalise(quat.multiply(np.broadcast_to(qR, self.orientation.shape),
                                                     self.orientation)),
            rotation=np.ascontiguousarray(np.einsum("ij,njk->nik", R, self.rotation)),
            velocity=vec(self.velocity), angular_momentum=vec(self.angular_momentum),
            angular_velocity=vec(self.angular_velocity), force=vec(self.force),
            torque=vec(self.torque),
            slot=_moved_slots(self.slot, R, t), wall_slot=_moved_slots(self.wall_slot, R, t),
            walls=tuple(moved_table(w, R, t) for w in self.walls))

    def subset(self, keep) -> State:
        """The bricks ``keep`` selects, with the history of their contacts among themselves and
        with the walls (a column's lower part, say, to vary its depth alone).

        Bricks are renumbered in their order; the sub-contacts of a pair that loses a brick are
        dropped, so the forces they carried are gone at the first step (the kept bricks then
        relax elastically, as under a removed load).

        Parameters
        ----------
        keep : (N,) array_like of bool, or of int
            A mask over the bricks, or the indices of the bricks to keep (kept in increasing
            order).
        """
        n = self.n_bricks
        k = np.asarray(keep)
        if k.dtype == bool:
            if k.shape != (n,):
                raise ValueError(f"keep is a mask of shape {k.shape}; expected ({n},), one "
                                 "value a brick")
            rows = np.flatnonzero(k)
        else:
            rows = np.unique(k.astype(np.int64, copy=False).ravel())
            if len(rows) and (rows[0] < 0 or rows[-1] >= n):
                raise ValueError(f"keep holds indices {rows[0]}..{rows[-1]}; expected indices "
                                 f"in 0..{n - 1}")
        new = np.full(n, -1, dtype=np.int64)
        new[rows] = np.arange(len(rows))
        pairs = new[self.pairs] if len(self.pairs) else self.pairs.reshape(0, 2)
        pk = np.all(pairs >= 0, axis=1)
        wk = new[self.wall_pairs[:, 0]] >= 0 if len(self.wall_pairs) else np.zeros(0, bool)
        wall_pairs = self.wall_pairs[wk].copy()
        wall_pairs[:, 0] = new[wall_pairs[:, 0]]
        # renumbering in increasing order keeps both lists sorted
        return replace(
            self, **{f: getattr(self, f)[rows].copy() for f in _BODY},
            pairs=pairs[pk], feat=self.feat[pk], slot=self.slot[pk], count=self.count[pk],
            wall_pairs=wall_pairs, wall_feat=self.wall_feat[wk], wall_slot=self.wall_slot[wk],
            wall_count=self.wall_count[wk])


def rotation_about(axis, angle_deg: float) -> np.ndarray:
    """The rotation matrix of ``angle_deg`` degrees about ``axis`` (right hand).

    Examples
    --------
    >>> np.round(rotation_about([0, 0, 1], 90.0) @ [1.0, 0, 0], 12)
    array([0., 1., 0.])
    """
    a = np.asarray(axis, dtype=np.float64)
    if a.shape != (3,) or not np.linalg.norm(a) > 0:
        raise ValueError(f"axis is {np.asarray(axis).tolist()}; expected a non-zero 3-vector")
    return quat.to_matrix(quat.from_axis_angle(a / np.linalg.norm(a),
                                               math.radians(float(angle_deg))))


def _moved_slots(slot, R, t):
    out = slot.copy()
    for c in (S_FT, S_N, S_C):
        out[..., c:c + 3] = slot[..., c:c + 3] @ R.T
    out[..., S_C:S_C + 3] += t
    return out


def _shape_rows(shapes) -> np.ndarray:
    return np.array([[*np.asarray(s.outer_dimensions, dtype=np.float64), s.sweep_radius,
                      s.density] for s in shapes], dtype=np.float64).reshape(-1, 5)


def _element_offsets(walls) -> np.ndarray:
    """First kernel element of each wall (:func:`compile_walls` order)."""
    owner = compile_walls(walls).owner
    return np.searchsorted(owner, np.arange(len(walls) + 1)).astype(np.int64)


def save_state(system: System, path, meta=None) -> pathlib.Path:
    """Write ``system``'s state with its contact history to ``path`` (``.npz``).

    The Verlet lists of ``system`` are rebuilt first (history carried), which does not change
    its motion; the file is written to a temporary name and renamed, so an interrupted save
    leaves no partial file.

    Parameters
    ----------
    system : System
    path : str or pathlib.Path
    meta : dict, optional
        JSON-serialisable facts to keep with the state (seed, command, settling time).

    Returns
    -------
    pathlib.Path
    """
    system.rebuild_lists()
    keep = np.flatnonzero(system.cnt > 0)
    wkeep = np.flatnonzero(system.wcnt > 0)
    owner = system.wall_arrays.owner
    first = _element_offsets(system.walls)
    wp = system.wpairs[wkeep]
    wall_pairs = np.stack([wp[:, 0], owner[wp[:, 1]], wp[:, 1] - first[owner[wp[:, 1]]]],
                          axis=1) if len(wp) else np.zeros((0, 3), dtype=np.int64)
    contact = {"brick_brick": system.brick_brick.as_dict(),
               "brick_substrate": system.brick_substrate.as_dict()}
    contact.update({k: v.as_dict() for k, v in system.wall_contacts.items()})
    walls = [wall_table(w) for w in system.walls]
    for w in walls:
        w.pop("remove_at", None)
    state = State(
        species=system.species, position=system.pos, orientation=system.quat,
        rotation=system.rot, velocity=system.vel, angular_momentum=system.angmom,
        angular_velocity=system.omg, force=system.force, torque=system.torque,
        pairs=system.pairs[keep], feat=system.feat[keep], slot=system.slot[keep],
        count=system.cnt[keep], wall_pairs=wall_pairs, wall_feat=system.wfeat[wkeep],
        wall_slot=system.wslot[wkeep], wall_count=system.wcnt[wkeep],
        shapes=_shape_rows(system.shapes), walls=tuple(walls), contact=contact,
        meta=meta or {})
    return write_state(state, path)


def write_state(state: State, path) -> pathlib.Path:
    """Write ``state`` to ``path`` (``.npz``), as :func:`save_state` does for a system.

    The file is written to a temporary name and renamed, so an interrupted write leaves no
    partial file.
    """
    path = pathlib.Path(path)
    arrays = {k: getattr(state, k) for k in _BODY + ("pairs", "count", "wall_pairs",
                                                     "wall_count", "shapes")}
    for prefix in ("", "wall_"):
        feat = getattr(state, prefix + "feat")
        cnt = getattr(state, prefix + "count")
        used = np.arange(feat.shape[1])[None, :] < cnt[:, None]
        arrays[prefix + "feat"] = feat[used]
        arrays[prefix + "slot"] = getattr(state, prefix + "slot")[used]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, state_version=np.int64(STATE_VERSION),
                        walls=np.array(json.dumps(list(state.walls))),
                        contact=np.array(json.dumps(state.contact)),
                        meta=np.array(json.dumps(state.meta or {})), **arrays)
    os.replace(tmp, path)
    return path


def read_state(path) -> State:
    """Read a state file written by :func:`save_state`.

    Raises
    ------
    StateError
        Naming the file and what is wrong with it.
    """
    path = pathlib.Path(path)
    try:
        with np.load(path, allow_pickle=False) as d:
            data = {k: d[k] for k in d.files}
    except FileNotFoundError:
        raise StateError(f"state file {path} does not exist") from None
    except (OSError, ValueError) as exc:
        raise StateError(f"cannot read state file {path}: {exc}") from None
    version = int(data.get("state_version", -1))
    if version != STATE_VERSION:
        raise StateError(f"{path} has state_version {version}; expected {STATE_VERSION} (a "
                         "file written by engine.save_state)")
    missing = [k for k in _BODY + _HISTORY + ("shapes", "walls", "contact") if k not in data]
    if missing:
        raise StateError(f"{path} lacks {', '.join(missing)}; expected a complete state")
    n = len(data["position"])
    for k in _BODY[1:]:
        if len(data[k]) != n:
            raise StateError(f"{path}: {k} has {len(data[k])} rows; expected {n} (one a brick)")
    for prefix in ("", "wall_"):
        pairs = data[prefix + "pairs"]
        cnt = data[prefix + "count"].astype(np.int64)
        feat, slot = data[prefix + "feat"], data[prefix + "slot"]
        m = int(cnt.sum())
        if (len(cnt) != len(pairs) or cnt.min(initial=1) < 1 or cnt.max(initial=0) > MAX_SUBCONTACTS
                or feat.shape != (m,) or slot.shape != (m, NSLOT)):
            raise StateError(f"{path}: {prefix}slot has shape {slot.shape} and {prefix}feat "
                             f"{feat.shape} for {len(pairs)} pairs of {m} sub-contacts; "
                             f"expected ({m}, {NSLOT}) and ({m},)")
        used = np.arange(MAX_SUBCONTACTS)[None, :] < cnt[:, None]
        full_feat = np.full((len(pairs), MAX_SUBCONTACTS), -1, dtype=np.int64)
        full_slot = np.zeros((len(pairs), MAX_SUBCONTACTS, NSLOT))
        full_feat[used] = feat
        full_slot[used] = slot
        data[prefix + "feat"], data[prefix + "slot"] = full_feat, full_slot
    return State(
        **{k: np.ascontiguousarray(data[k]) for k in _BODY + _HISTORY + ("shapes",)},
        walls=tuple(json.loads(str(data["walls"]))),
        contact=json.loads(str(data["contact"])),
        meta=json.loads(str(data["meta"])) if "meta" in data else {})


def system_from_state(state: State, shapes, walls, brick_brick, brick_substrate, dt,
                      wall_contacts=None, **kwargs) -> System:
    """A :class:`System` that continues ``state``: same bodies, same contact history.

    Parameters
    ----------
    state : State
        Placed where the run needs it (:meth:`State.placed`).
    shapes : sequence of Shape
        Must match the state's shapes (sizes, sweep radius, density).
    walls : sequence of walls
        The run's walls. The history of a state wall goes to the run's wall of the same name
        (same type and element count); a state wall absent from ``walls`` loses its contacts.
    brick_brick, brick_substrate, dt, wall_contacts, **kwargs
        As :class:`System`.

    Raises
    ------
    StateError
        When the shapes differ or a named wall does not match.
    """
    rows = _shape_rows(shapes)
    if rows.shape != state.shapes.shape or not np.allclose(rows, state.shapes, rtol=1e-9,
                                                           atol=0.0):
        raise StateError(f"the scenario's shapes {rows.tolist()} differ from the state's "
                         f"{state.shapes.tolist()} (outer sizes, sweep radius, density)")
    if len(state.species) and state.species.max() >= len(shapes):
        raise StateError(f"the state has species up to {int(state.species.max())}; the "
                         f"scenario has {len(shapes)} shape(s)")
    system = System(shapes, state.species, state.position, state.orientation, state.velocity,
                    state.angular_velocity, walls, brick_brick, brick_substrate, dt,
                    wall_contacts=wall_contacts, **kwargs)
    # The saved dynamic state exactly (the constructor derives some of it from the velocities).
    for name, src in (("vel", "velocity"), ("angmom", "angular_momentum"),
                      ("omg", "angular_velocity"), ("rot", "rotation"), ("quat", "orientation"),
                      ("force", "force"), ("torque", "torque")):
        getattr(system, name)[:] = getattr(state, src)
    # Wall history: state wall index -> this system's element index, by wall name.
    names = [getattr(w, "name", "") for w in system.walls]
    first = _element_offsets(system.walls)
    target = np.full(len(state.walls), -1, dtype=np.int64)
    for k, table in enumerate(state.walls):
        if table["name"] in names:
            j = names.index(table["name"])
            kind = type(system.walls[j]).__name__.lower().replace("trianglemesh", "mesh")
            if kind != table["type"]:
                raise StateError(f"wall {table['name']!r} is a {kind} in the scenario and a "
                                 f"{table['type']} in the state; expected the same wall")
            target[k] = first[j]
    wp = state.wall_pairs
    keep = target[wp[:, 1]] >= 0 if len(wp) else np.zeros(0, dtype=bool)
    element = target[wp[keep, 1]] + wp[keep, 2]
    wpairs = np.stack([wp[keep, 0], element], axis=1).astype(np.int64).reshape(-1, 2)
    order = np.lexsort((wpairs[:, 1], wpairs[:, 0]))
    system.restore_history(state.pairs, state.feat, state.slot, state.count, wpairs[order],
                  state.wall_feat[keep][order], state.wall_slot[keep][order],
                  state.wall_count[keep][order])
    return system
