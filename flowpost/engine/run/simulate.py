"""Run a scenario and write the run file (docs/schema.md), with checkpoints and resume.

``simulate(scenario, output)`` builds a :class:`flowpost.engine.dem.system.System` from the scenario, writes a
frame every ``output.interval`` through :class:`flowpost.io.RunWriter`, saves a checkpoint (state,
Verlet lists and contact history) every ``output.checkpoint_every`` frames next to the output,
and stops at ``time.t_max`` or by the stop rule (:class:`StopRule`: the kinetic energy below
``time.stop_kinetic_energy``, or below ``time.stop_fraction`` of its peak for ``time.stop_hold``,
after ``time.stop_after``). ``resume=True`` continues from the last checkpoint exactly as the
uninterrupted run would (same kernels, same lists, same history: bit-identical state).

A step that moves a body by more than half its smallest size, a non-finite value, or a total
energy that rises above its initial value by more than 1 % of the energy scale stops the run with
:class:`SimulationError`; every frame written before stays in the file.
"""

from __future__ import annotations

import logging
import math
import os
import pathlib
import sys
import time as _time
from collections.abc import Callable

import numpy as np

from flowpost.engine.dem.system import System
from flowpost.engine.dem.walls import TriangleMesh

from .scenario import Scenario, load_scenario

__all__ = ["simulate", "build_system", "SimulationError", "SimulationInterrupted",
           "checkpoint_path", "run_finished", "StopRule", "PROGRESS_LINE_S"]

logger = logging.getLogger(__name__)
#: Seconds between two progress lines of a run with ``progress="lines"`` (no terminal).
PROGRESS_LINE_S = 30.0
#: Relative rise of the total energy (fraction of the energy scale) taken as an instability.
ENERGY_RISE_TOLERANCE = 0.01


class SimulationError(RuntimeError):
    """The run became unstable or cannot continue."""


class SimulationInterrupted(SimulationError):
    """The run was stopped on request at a frame, with its checkpoint saved for a resume."""


def checkpoint_path(output) -> pathlib.Path:
    """Where :func:`simulate` keeps the checkpoint of ``output``."""
    output = pathlib.Path(output)
    return output.with_name(output.name + ".checkpoint.npz")


def build_system(scenario: Scenario) -> System:
    """The :class:`System` at t = 0 for a scenario (continuing its state file, if any)."""
    common = dict(skin=scenario.output.skin, segment_edges=scenario.output.segment_edges,
                  wall_contacts=scenario.wall_contacts)
    if scenario.state is not None:
        from flowpost.engine.dem.saved_state import system_from_state

        return system_from_state(scenario.state, list(scenario.shapes), list(scenario.walls),
                                 scenario.brick_brick, scenario.brick_substrate,
                                 scenario.time.dt, **common)
    b = scenario.bricks
    return System(list(scenario.shapes), b.species, b.position, b.orientation, b.velocity,
                  b.angular_velocity, list(scenario.walls), scenario.brick_brick,
                  scenario.brick_substrate, scenario.time.dt, **common)


def _substrate_mesh(scenario: Scenario):
    """Triangles of the substrate for plots: the slope and plane over the scene extent, and any
    mesh walls."""
    verts, tris = [], []
    sc = scenario.scene
    (x_lo, x_hi), (z_lo, z_hi) = sc.extent_x, sc.extent_z
    if sc.slope_angle_deg is not None:
        tan = math.tan(math.radians(sc.slope_angle_deg))
        x0 = sc.transition_x
        for xa, xb in ((min(x_lo, x0), x0), (x0, max(x_hi, x0))):
            ya = -(xa - x0) * tan if xa < x0 else 0.0
            yb = -(xb - x0) * tan if xb < x0 else 0.0
            k = len(verts)
            verts += [[xa, ya, z_lo], [xb, yb, z_lo], [xb, yb, z_hi], [xa, ya, z_hi]]
            tris += [[k, k + 2, k + 1], [k, k + 3, k + 2]]
    for w in scenario.walls:
        if isinstance(w, TriangleMesh):
            k = len(verts)
            verts += w.vertices.tolist()
            tris += (w.triangles + k).tolist()
    return (np.asarray(verts, dtype=np.float64).reshape(-1, 3),
            np.asarray(tris, dtype=np.int64).reshape(-1, 3))


def _nominal_volume(scenario: Scenario):
    """``(volume m^3, how)``: the bulk volume of the released material, or None when unknown.

    From a packing state whose ``meta`` records its ``bulk_solid_fraction``: the bricks' volume
    divided by it (the volume the settled packing fills in its box: the paper's 40 L of bricks at
    1,000 / 1,700 kg/m^3). From a ``bricks.fill``: the fill box's volume.
    """
    state = scenario.state
    phi = (state.meta or {}).get("bulk_solid_fraction") if state is not None else None
    if isinstance(phi, int | float) and 0.0 < phi <= 1.0:
        solid = float(sum(scenario.shapes[int(k)].volume for k in scenario.bricks.species))
        return solid / float(phi), "packing: particle volume / bulk solid fraction of the state"
    fill = scenario.data.get("bricks", {}).get("fill")
    if fill:
        size = np.asarray(fill["box_max"], float) - np.asarray(fill["box_min"], float)
        return float(np.prod(size)), "release box: the bricks.fill box"
    return None


def _parameters(scenario: Scenario) -> dict:
    verts, tris = _substrate_mesh(scenario)
    sc = scenario.scene
    scene = {
        "slope_angle_deg": float("nan") if sc.slope_angle_deg is None else sc.slope_angle_deg,
        "transition_x": sc.transition_x,
        "substrate_vertices": verts,
        "substrate_triangles": tris,
        "wall_names": ",".join(getattr(w, "name", "") for w in scenario.walls),
    }
    fill = scenario.data.get("bricks", {}).get("fill")
    if fill:
        scene["release_box_min"] = np.asarray(fill["box_min"], dtype=np.float64)
        scene["release_box_max"] = np.asarray(fill["box_max"], dtype=np.float64)
    nominal = _nominal_volume(scenario)
    if nominal is not None:
        scene["nominal_volume"], scene["nominal_volume_source"] = nominal
    gate = [w.remove_at for w in scenario.walls if math.isfinite(w.remove_at)]
    if gate:
        scene["release_time"] = float(min(gate))
    contact = {"brick_brick": scenario.brick_brick.as_dict(),
               "brick_substrate": scenario.brick_substrate.as_dict()}
    contact.update({k: v.as_dict() for k, v in scenario.wall_contacts.items()})
    return {"contact": contact, "scene": scene}


def _energy_scale(system: System, e0: float) -> float:
    e = system.energy()
    moving = sum(v for k, v in e.items() if k != "potential")
    return max(abs(e0), abs(moving), 1e-12)


def _save_checkpoint(path: pathlib.Path, system: System, frames: int, e0: float, toml: str,
                     stop: StopRule, wall_s: float):
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, frames=np.int64(frames), e0=np.float64(e0), toml=np.array(toml),
             stop_rule=np.array([stop.peak, stop.below_since]), wall_s=np.float64(wall_s),
             **system.state_dict())
    os.replace(tmp, path)


def _record_wall_time(output: pathlib.Path, wall_s: float, finished: str | None = None) -> None:
    """Set the run file's root attribute ``wall_s``: the wall-clock seconds spent making its
    frames, summed over the stretches of a resumed run (docs/schema.md), and, for a run that
    ended, ``finished``: why (``"stop rule"`` or ``"t_max"``). Written after the writer has
    closed, because an HDF5 file in SWMR mode cannot gain attributes."""
    import h5py

    with h5py.File(output, "r+") as f:
        f.attrs["wall_s"] = np.float64(wall_s)
        if finished is not None:
            f.attrs["finished"] = finished


def run_finished(output) -> str | None:
    """Why the run in ``output`` ended (``"stop rule"``, ``"t_max"``), or None for a run that
    has not ended (stopped, killed, still running) or was written before the attribute
    existed."""
    from flowpost.io.hdf5 import open_hdf5

    # open_hdf5: a file left by a killed writer (marked as being written) opens read-only
    with open_hdf5(output) as f:
        v = f.attrs.get("finished")
    return None if v is None else (v.decode() if isinstance(v, bytes) else str(v))


def run_wall_time(output) -> float | None:
    """The run file's ``wall_s`` attribute (seconds), or None for a file without one (written
    before it existed, by another program, or by a run killed before its end)."""
    from flowpost.io.hdf5 import open_hdf5

    with open_hdf5(output) as f:
        v = f.attrs.get("wall_s")
    return None if v is None else float(v)


class StopRule:
    """The end of motion (docs/engine.md): after ``stop_after`` s, the kinetic energy (all
    terms) below ``stop_kinetic_energy`` J, or below ``stop_fraction`` of its peak so far for
    ``stop_hold`` s, at the frames."""

    def __init__(self, spec):
        self.spec = spec
        self.peak = 0.0
        self.below_since = math.nan

    def __call__(self, t: float, ek: float) -> bool:
        s = self.spec
        self.peak = max(self.peak, ek)
        if t < s.stop_after - 1e-12:
            return False
        if s.stop_kinetic_energy > 0 and ek < s.stop_kinetic_energy:
            return True
        if s.stop_fraction > 0 and self.peak > 0 and ek < s.stop_fraction * self.peak:
            if math.isnan(self.below_since):
                self.below_since = t
            return t - self.below_since >= s.stop_hold - 1e-12
        self.below_since = math.nan
        return False


def simulate(scenario: Scenario | str | os.PathLike, output: str | os.PathLike,
             progress: bool | str = True, resume: bool = False, overwrite: bool = False,
             stop_requested: Callable[[], bool] | None = None) -> pathlib.Path:
    """Run a scenario and write its run file.

    Parameters
    ----------
    scenario : Scenario, str or pathlib.Path
        A loaded scenario or a TOML file.
    output : str or pathlib.Path
        The run file (HDF5, docs/schema.md) to write.
    progress : bool or "lines"
        Show a tqdm bar of simulated time with the speed in brick-steps per second (True); or,
        where no terminal shows a bar (a pipe, ``nohup``), a line on stderr about every
        :data:`PROGRESS_LINE_S` seconds (``"lines"``); or nothing (False).
    resume : bool
        Continue ``output`` from its checkpoint (``<output>.checkpoint.npz``); a run that
        ended already (its ``finished`` attribute) is left as it is. A run that ends removes
        its checkpoint; a stopped one keeps it.
    overwrite : bool
        Replace an existing ``output`` when not resuming.
    stop_requested : callable, optional
        Asked after each frame is written; when it returns True the run saves its checkpoint
        there and raises :class:`SimulationInterrupted`, so that ``resume=True`` continues it
        (``flowpost simulate`` sets it from SIGTERM: without it, a run stopped before its first
        checkpoint, ``output.checkpoint_every`` frames in, leaves nothing to resume).

    Returns
    -------
    pathlib.Path
        ``output``.

    Raises
    ------
    SimulationError
        On instability (frames written before are kept) or when resume is impossible.
    SimulationInterrupted
        When ``stop_requested`` asked for a stop (the checkpoint is saved).

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost import engine
    >>> sc = engine.load_scenario({"bricks": {"list": [{"position": [0.1, 0.01, 0.0]}]},
    ...                            "scene": {"slope_angle_deg": 30.0},
    ...                            "time": {"t_max": 0.002}, "output": {"interval": 0.001}})
    >>> path = simulate(sc, os.path.join(tempfile.mkdtemp(), "run.h5"), progress=False)
    >>> import flowpost
    >>> flowpost.open_run(path).n_frames
    3
    """
    from flowpost.io import run_lock

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    output = pathlib.Path(output)
    # one writer a run: a second simulate of the same file (a --resume while the first still
    # runs) would replace it under the first
    with run_lock(output):
        if resume and output.exists() and run_finished(output) is not None:
            # a finished run has nothing left to do (its checkpoint is gone): resuming it is
            # a no-op, so that a sweep or a script may resume whatever it finds
            logger.info("%s ended already (%s): nothing to resume", output,
                        run_finished(output))
            return output
        wall_s, finished = _run(scenario, output, progress, resume, overwrite, stop_requested)
        _record_wall_time(output, wall_s, finished)
        # the run ended: its checkpoint (the state to resume from) is of no more use
        checkpoint_path(output).unlink(missing_ok=True)
    return output


def _run(scenario: Scenario, output: pathlib.Path, progress, resume, overwrite,
         stop_requested) -> tuple[float, str | None]:
    """:func:`simulate`'s work, under its run lock. Returns the run's wall time (s): this
    stretch's plus what its checkpoint had spent before (work after the last checkpoint of a
    killed stretch is redone, so it is not counted), and why it ended (``"stop rule"``,
    ``"t_max"``)."""
    from flowpost.io import RunWriter

    t_start = _time.perf_counter()
    wall_before = 0.0

    def spent() -> float:
        return wall_before + _time.perf_counter() - t_start

    ckpt = checkpoint_path(output)
    dt = scenario.time.dt
    per_frame = int(round(scenario.output.interval / dt))
    if abs(per_frame * dt - scenario.output.interval) > 1e-9 * scenario.output.interval:
        raise SimulationError(f"output.interval ({scenario.output.interval} s) is not a multiple "
                              f"of time.dt ({dt} s)")
    n_frames_max = int(math.floor(scenario.time.t_max / scenario.output.interval + 1e-9))
    system = build_system(scenario)
    stop_rule = StopRule(scenario.time)
    if resume:
        if not ckpt.exists() or not output.exists():
            raise SimulationError(f"cannot resume {output}: no checkpoint {ckpt.name} beside it")
        with np.load(ckpt) as d:
            if str(d["toml"]) != scenario.toml:
                raise SimulationError(f"cannot resume {output}: its checkpoint was made from a "
                                      "different scenario")
            system.load_state(d)
            frames = int(d["frames"])
            e0 = float(d["e0"])
            if "stop_rule" in d:
                stop_rule.peak, stop_rule.below_since = (float(x) for x in d["stop_rule"])
            # checkpoints written before wall_s existed: the earlier stretches are unknown
            wall_before = float(d["wall_s"]) if "wall_s" in d else math.nan
        writer = RunWriter.reopen(output, n_frames=frames)
    else:
        if output.exists() and not overwrite:
            raise FileExistsError(f"{output} exists; pass resume=True to continue it or "
                                  "overwrite=True to replace it")
        ckpt.unlink(missing_ok=True)
        shapes = [s.to_record() for s in scenario.shapes]
        writer = RunWriter(output, shapes=shapes, species=system.species, mass=system.mass,
                           parameters=_parameters(scenario), scenario_toml=scenario.toml,
                           segment_edges=scenario.output.segment_edges, overwrite=True,
                           creator="engine", energy_names=system.energy_names)
        e0 = system.total_energy()
        _write_frame(writer, system)
        frames = 1
    n = len(system.pos)
    bar = None
    lines = progress == "lines"
    next_line = _time.perf_counter() + PROGRESS_LINE_S
    if progress and not lines:
        from tqdm.auto import tqdm

        bar = tqdm(total=round(n_frames_max * scenario.output.interval, 6), unit="s",
                   initial=round((frames - 1) * scenario.output.interval, 6),
                   desc=f"{scenario.name} ({n} bricks)", bar_format="{l_bar}{bar}| {n:.3f}/"
                   "{total:.3f} s [{elapsed}<{remaining}{postfix}]")
    done = False
    try:
        while frames <= n_frames_max:
            target = frames * per_frame
            t_wall = _time.perf_counter()
            steps0 = system.step
            while system.step < target:
                event = system.next_wall_event()
                stop = target
                if math.isfinite(event):
                    stop = min(stop, max(system.step + 1, int(round(event / dt))))
                res = system.advance(stop - system.step)
                if res.unstable:
                    raise SimulationError(
                        f"the run became unstable at t = {system.time:.6g} s (a body moved more "
                        f"than half its size in one step, or a value became non-finite); "
                        f"try a smaller time.dt than {dt}; {frames} frame(s) kept in {output}")
            e = system.total_energy()
            if e - e0 > ENERGY_RISE_TOLERANCE * _energy_scale(system, e0):
                raise SimulationError(
                    f"the total energy rose from {e0:.6g} J to {e:.6g} J by t = "
                    f"{system.time:.6g} s without a source: the run is unstable; try a smaller "
                    f"time.dt than {dt}; {frames} frame(s) kept in {output}")
            _write_frame(writer, system)
            frames += 1
            if bar is not None:
                elapsed = max(_time.perf_counter() - t_wall, 1e-9)
                bar.set_postfix_str(f"{n * (system.step - steps0) / elapsed:.3g} brick-steps/s")
                bar.update(scenario.output.interval)
            if lines and _time.perf_counter() >= next_line:
                next_line = _time.perf_counter() + PROGRESS_LINE_S
                elapsed = max(_time.perf_counter() - t_wall, 1e-9)
                print(f"{scenario.name}: t = {system.time:.3f} of {scenario.time.t_max:g} s, "
                      f"{frames} frames, {n * (system.step - steps0) / elapsed:.3g} "
                      f"brick-steps/s, {spent():.0f} s so far", file=sys.stderr, flush=True)
            ek = sum(v for k, v in system.energy().items() if k.startswith("kinetic"))
            done = stop_rule(system.time, ek)
            interrupted = not done and stop_requested is not None and stop_requested()
            if (frames - 1) % scenario.output.checkpoint_every == 0 or interrupted:
                _save_checkpoint(ckpt, system, frames, e0, scenario.toml, stop_rule, spent())
            if done:
                break
            if interrupted:
                writer.close()
                _record_wall_time(output, spent())
                raise SimulationInterrupted(
                    f"stopped at t = {system.time:.6g} s on request; {frames} frame(s) kept in "
                    f"{output} and its checkpoint saved: resume to continue")
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    return spent(), ("stop rule" if done else "t_max")


def _write_frame(writer, system: System):
    writer.append_frame(system.step, system.time, system.pos, system.quat, system.vel,
                        system.angular_velocity, energy=system.energy(),
                        dissipation_by_segment=system.seg.copy()
                        if system.segment_edges is not None else None)

