"""The demo's simulation: the small reference avalanche, reused or resumed when it can be.

``flowpost demo`` is :func:`simulate_demo` followed by :func:`flowpost.report.write_report`; the
command only parses its arguments. The demo scenario (``examples/reference-small.toml``, 600 bricks
in a box lying on the 45 degree slope) and the packing it starts from ship with the package
(:func:`demo_scenario`), so the demo also runs from an installed wheel.
"""

from __future__ import annotations

import importlib.resources
import logging
import pathlib
from dataclasses import dataclass

__all__ = ["DEMO_SCENARIO", "DemoRun", "demo_scenario", "simulate_demo", "finished_run",
           "interrupted_run"]

logger = logging.getLogger(__name__)

DEMO_SCENARIO = pathlib.PurePosixPath("examples") / "reference-small.toml"
"""The demo's scenario, relative to the repository root (in a wheel: package data
``flowpost/engine/examples/``, pyproject.toml's ``package-dir``)."""


def demo_scenario() -> pathlib.Path:
    """The demo's scenario file: the installed package data, else ``examples/`` of the source
    tree this package runs from.

    Raises
    ------
    FileNotFoundError
        Neither holds it.

    Examples
    --------
    >>> demo_scenario().name
    'reference-small.toml'
    """
    try:
        shipped = importlib.resources.files("flowpost.engine.examples") / DEMO_SCENARIO.name
        if shipped.is_file():
            return pathlib.Path(str(shipped))
    except ModuleNotFoundError:             # a source checkout: examples/ is beside flowpost/
        pass
    root = pathlib.Path(__file__).resolve().parents[3]     # run/ is in engine/, in flowpost/
    path = root / DEMO_SCENARIO
    if not path.exists():
        raise FileNotFoundError(f"the demo scenario {DEMO_SCENARIO} is neither installed with "
                                f"the engine nor beside it ({root}); reinstall flowpost or run "
                                "flowpost simulate on a scenario file")
    return path


@dataclass(frozen=True)
class DemoRun:
    """What :func:`simulate_demo` did.

    Attributes
    ----------
    path : pathlib.Path
        The run file.
    how : str
        ``"reused"`` (a finished run of the same scenario was there), ``"resumed"`` (from an
        interrupted demo's checkpoint) or ``"simulated"``.
    seconds : float, s
        Wall time of the simulation (0 when reused).
    """

    path: pathlib.Path
    how: str
    seconds: float


def simulate_demo(out_dir, scenario=None, overrides=(), progress: bool = False,
                  force: bool = False, threads: int | None = None) -> DemoRun:
    """Simulate the demo scenario into ``out_dir/<name>.h5``.

    A finished run of the same scenario already there is reused; one left by an interrupted
    demo is resumed from its checkpoint; ``force`` simulates anew in any case. What it is about
    to do is logged (INFO of this module's logger).

    Parameters
    ----------
    out_dir : path-like
        Folder of the run file (made if needed).
    scenario : path-like, optional
        Another scenario file (default :func:`demo_scenario`).
    overrides : sequence of str
        ``KEY=VALUE`` overrides of the scenario (``flowpost demo --set``).
    progress : bool
        A progress bar.
    force : bool
        Simulate even when a finished run is there.
    threads : int, optional
        Engine threads (default: :func:`flowpost.engine.dem.threads.default_threads`, every CPU).
    """
    import time

    from flowpost.engine.dem.threads import set_threads

    from .scenario import load_scenario
    from .simulate import checkpoint_path, simulate

    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario = demo_scenario() if scenario is None else pathlib.Path(scenario)
    sc = load_scenario(scenario, overrides=list(overrides))
    run_path = out_dir / f"{sc.name}.h5"
    if not force and run_path.exists() and finished_run(run_path, sc):
        logger.info("reusing the finished run %s", run_path)
        return DemoRun(run_path, "reused", 0.0)
    resume = (not force and run_path.exists() and checkpoint_path(run_path).exists()
              and interrupted_run(run_path, sc))
    n = set_threads(threads)
    logger.info("simulating %s: %d bricks, dt = %g s, up to %g s%s, %d thread(s)", sc.name,
                sc.bricks.count, sc.time.dt, sc.time.t_max, " (resumed)" if resume else "", n)
    t0 = time.perf_counter()
    simulate(sc, run_path, progress=progress, resume=resume, overwrite=True)
    return DemoRun(run_path, "resumed" if resume else "simulated", time.perf_counter() - t0)


def finished_run(run_path, sc) -> bool:
    """The run file was written from scenario ``sc`` and reached its t_max or its stop rule."""
    from flowpost.io import open_run

    try:
        with open_run(run_path) as run:
            if run.scenario.strip() != sc.toml.strip() or run.n_frames < 2:
                return False
            t_end = float(run.time[-1])
            if t_end >= sc.time.t_max - 1.5 * sc.output.interval:
                return True
            e = run.energy
            ek = sum(float(e[k].values[-1]) for k in e.data_vars if k.startswith("kinetic"))
            return (sc.time.stop_kinetic_energy > 0 and t_end >= sc.time.stop_after
                    and ek < sc.time.stop_kinetic_energy)
    except (OSError, ValueError, KeyError):
        return False


def interrupted_run(run_path, sc) -> bool:
    """The checkpoint beside the run file is of scenario ``sc`` (so the run can be resumed)."""
    import numpy as np

    from .simulate import checkpoint_path

    try:
        with np.load(checkpoint_path(run_path)) as d:
            return str(d["toml"]) == sc.toml
    except (OSError, ValueError, KeyError):
        return False
