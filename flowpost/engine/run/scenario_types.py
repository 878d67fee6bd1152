"""The validated scenario: the frozen dataclasses :func:`flowpost.engine.run.scenario.load_scenario`
returns (:class:`Scenario` and its parts) and the error it raises (:class:`ScenarioError`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flowpost.engine.dem.shapes import Shape
from flowpost.engine.dem.system import ContactParameters

__all__ = ["Scenario", "Bricks", "TimeSpec", "OutputSpec", "SceneSpec", "ScenarioError"]


class ScenarioError(ValueError):
    """A scenario key is unknown, of the wrong type or non-physical."""


@dataclass(frozen=True)
class Bricks:
    """Initial state of the bricks. Arrays: (N,) species, (N, 3) position m, (N, 4) orientation,
    (N, 3) velocity m/s, (N, 3) angular_velocity rad/s (lab)."""

    species: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray

    @property
    def count(self) -> int:
        return len(self.position)


@dataclass(frozen=True)
class TimeSpec:
    """``[time]``: step and end, s; the stop rules (docs/engine.md): the kinetic energy below
    ``stop_kinetic_energy`` J, or below ``stop_fraction`` of its peak for ``stop_hold`` s, either
    only after ``stop_after`` s."""

    dt: float
    t_max: float
    stop_kinetic_energy: float
    stop_after: float
    stop_fraction: float = 0.0
    stop_hold: float = 0.0


@dataclass(frozen=True)
class OutputSpec:
    interval: float
    checkpoint_every: int
    segment_width: float
    segment_range: tuple[float, float]
    skin: float

    @property
    def segment_edges(self) -> np.ndarray:
        lo, hi = self.segment_range
        n = max(1, int(round((hi - lo) / self.segment_width)))
        return lo + self.segment_width * np.arange(n + 1)


@dataclass(frozen=True)
class SceneSpec:
    """The substrate as the paper describes it, for the run file's ``/parameters/scene``."""

    slope_angle_deg: float | None
    transition_x: float
    extent_x: tuple[float, float]
    extent_z: tuple[float, float]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``wall_contacts`` holds the wall classes besides brick_substrate
    (``[contact.<name>]``); ``state`` the placed
    :class:`flowpost.engine.dem.saved_state.State` the bricks start from (``[bricks.state]``),
    whose walls are part of ``walls``, or None."""

    name: str
    shapes: tuple[Shape, ...]
    bricks: Bricks
    brick_brick: ContactParameters
    brick_substrate: ContactParameters
    scene: SceneSpec
    walls: tuple
    time: TimeSpec
    output: OutputSpec
    toml: str
    data: dict
    wall_contacts: dict = field(default_factory=dict)
    state: object = None
