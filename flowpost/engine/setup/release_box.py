"""Where the release box goes on the scene, and which of its walls the release removes.

The paper says only "this box was then moved to its correct position on the inclined plane"
and "positioned at a height of 1 m above the inclined plane" (docs/scenarios.md, "The
release"). The packing settles in the box with its floor horizontal; the box is then placed,
with the packing as one rigid body, in one of three ways (``placement``, :func:`box_placement`),
each at the same launch height for every slope angle (the paper's Sect. 5):

- ``"lying"`` (the default): the box lies on the inclined plane, turned by minus the slope
  angle about Z, its floor parallel to the slope and ``clearance`` (5 mm) from it along the
  normal (from the crests of an undulating slope), its floor's centre ``base_height`` (1 m)
  above the horizontal plane, so at ``x = transition_x + (clearance - base_height cos(theta)) /
  sin(theta)``. The experiment the paper models released its material "from a wooden
  container on the tilting panel" (Manzella and Labiouse 2009), and this start gives the
  paper's dissipation shares at full size (docs/validation.md). It is released by removing all
  walls at t = 0 (``release="all"``) or the floor and the downslope face (``"gate"``).
- ``"upright"``: the box keeps the orientation it was filled in, walls vertical, long side
  (0.4 m) along X, and stands on the inclined plane: its floor's centre ``base_height`` (1 m)
  above the horizontal plane, its floor's upslope edge ``clearance`` (5 cm) vertically above
  the slope, so at ``x = transition_x + length / 2 - (base_height - clearance) / tan(theta)``;
  only its floor is removed (``release="floor"``, the text's "its lower face removed at t = 0").
- ``"above-slope"``: upright, the floor's centre ``drop_height`` (1 m) vertically above the
  slope and ``base_height`` (1.6 m) above the horizontal plane, so at
  ``x = transition_x - (base_height - drop_height) / tan(theta)``: a 1 m free fall onto the slope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flowpost.core.checks import as_nonnegative, as_positive

from .box_packing import BOX_WALLS

__all__ = ["BASE_HEIGHT", "PLACEMENTS", "CLEARANCE", "RELEASES", "DEFAULT_RELEASE", "Placement",
           "box_placement", "release_walls"]

#: Height of the floor centre above the horizontal plane, m, for each placement of the release
#: box (module docstring): lying on the slope, standing on it, or held 1 m above it. The first
#: is the default.
BASE_HEIGHT = {"lying": 1.0, "upright": 1.0, "above-slope": 1.6}
#: The placements, the default first.
PLACEMENTS = tuple(BASE_HEIGHT)
#: Default gap, m, between the box's floor and the slope: lying, along the slope's normal
#: (5 mm, the floor parallel to the slope); upright, vertically below the floor's upslope edge.
CLEARANCE = {"lying": 0.005, "upright": 0.05}
#: The releases: the walls removed at t = 0. ``all``: the box lifted off the mass; ``gate``: the
#: floor and the downslope face (+X in the box's frame), the box opened at its lower end;
#: ``floor``: only the floor, the paper's words ("its lower face removed at t = 0").
RELEASES = {"all": BOX_WALLS, "gate": ("box_floor", "box_front"), "floor": ("box_floor",)}
#: The release of each placement unless one is given. Lying, the floor holds nothing up (the
#: slope does), so all walls go, as in the full-size run that meets the paper's shares
#: (docs/validation.md); upright and above the slope, the floor, as the paper says.
DEFAULT_RELEASE = {"lying": "all", "upright": "floor", "above-slope": "floor"}


@dataclass(frozen=True)
class Placement:
    """Where the release box is put: the rigid motion ``x -> R x + origin`` from the box's own
    frame (floor centre at the origin, floor horizontal, long side along +X, the downslope
    face at +X) to the lab.

    Attributes
    ----------
    name : str
        One of :data:`PLACEMENTS`.
    rotate_deg : float, degrees
        The turn about +Z (0 upright and above the slope; minus the slope angle lying, so that
        the floor is parallel to the slope).
    origin : (3,) ndarray of float, m
        The floor centre in the lab.
    gap : float, m
        Lying: the floor's distance from the slope (its crests on an undulating one) along the
        normal; upright: the vertical gap under the floor's upslope edge; above the slope: the
        floor centre's height above the slope.
    standoff : float, m
        Lying: the height of the surface the floor clears (an undulating slope's crests) above
        the mean slope plane, along its normal; 0 on a plane.
    """

    name: str
    rotate_deg: float
    origin: np.ndarray
    gap: float
    standoff: float = 0.0

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation matrix, box frame -> lab."""
        from flowpost.engine.dem.saved_state import rotation_about

        return rotation_about((0.0, 0.0, 1.0), self.rotate_deg)

    def along_slope(self, slope_angle_deg: float, transition_x: float = 0.0) -> float:
        """Distance up the slope, m, from the break in slope to the floor centre's foot."""
        theta = math.radians(slope_angle_deg)
        x, y = self.origin[0] - transition_x, self.origin[1]
        return float(-x * math.cos(theta) + y * math.sin(theta))

    def describe(self, slope_angle_deg: float, release: str) -> str:
        """The placement and the release in words, for a scenario file's header."""
        x, y = self.origin[0], self.origin[1]
        if self.name == "lying":
            off = (f"{self.gap * 1e3:g} mm from it along the normal" if not self.standoff else
                   f"{self.gap * 1e3:g} mm from its crests along the normal "
                   f"({(self.gap + self.standoff) * 1e3:g} mm from the mean plane)")
            where = (f"the box is turned by {self.rotate_deg:g} degrees about Z to lie on the "
                     f"{slope_angle_deg:g} degree slope, its floor parallel to the slope and "
                     f"{off}, its floor's centre {y:g} m above the horizontal plane "
                     f"(X = {x:.5f} m)")
        elif self.name == "upright":
            where = (f"the box, upright, long side along X, stands on the {slope_angle_deg:g} "
                     f"degree slope: its floor's centre {y:g} m above the horizontal plane "
                     f"(X = {x:.5f} m), its floor's upslope edge {self.gap * 1e2:g} cm above "
                     "the slope")
        else:
            where = (f"the box, upright, long side along X, is held with its floor's centre "
                     f"{self.gap:g} m vertically above the {slope_angle_deg:g} degree slope and "
                     f"{y:g} m above the horizontal plane (X = {x:.5f} m)")
        gone = ("all five walls are removed at t = 0" if release == "all" else
                "the floor and the downslope face are removed at t = 0 (a gate)"
                if release == "gate" else "only the floor is removed at t = 0")
        return (f"Placement {self.name} (flowpost prepare --placement {self.name}): {where}. "
                f"Release {release} (--release {release}): {gone}.")


def box_placement(placement: str, box, slope_angle_deg: float = 45.0,
                  base_height: float | None = None, clearance: float | None = None,
                  drop_height: float = 1.0, transition_x: float = 0.0,
                  standoff: float = 0.0) -> Placement:
    """Place the release box on the scene, for any slope angle (module docstring).

    Parameters
    ----------
    placement : {"lying", "upright", "above-slope"}
    box : (3,) sequence of float, m
        Inner length (X), width (Z) and height (Y) of the box.
    slope_angle_deg : float, degrees
    base_height : float, m, optional
        Height of the floor centre above the horizontal plane (default :data:`BASE_HEIGHT`).
    clearance : float, m, optional
        Lying: the floor's distance from the slope along its normal; upright: the vertical gap
        under the floor's upslope edge (default :data:`CLEARANCE`). Not above the slope.
    drop_height : float, m
        Above the slope only: the floor centre's height above the slope below it.
    transition_x : float, m
        X of the break in slope (the slope is ``y = -(x - transition_x) tan(theta)``).
    standoff : float, m
        Lying only: how far the surface the floor must clear stands above the mean slope plane
        along its normal (an undulating slope's crests: :func:`undulation_crest`).

    Returns
    -------
    Placement

    Raises
    ------
    ValueError
        An unknown placement, or a box that would reach past the break in slope or cut it.

    Examples
    --------
    >>> p = box_placement("lying", (0.4, 0.6, 0.2), 45.0)
    >>> p.rotate_deg, [round(float(c), 5) for c in p.origin]
    (-45.0, [-0.99293, 1.0, 0.0])
    >>> [round(float(c), 4) for c in box_placement("upright", (0.4, 0.2, 0.6), 45.0).origin]
    [-0.75, 1.0, 0.0]
    """
    if placement not in PLACEMENTS:
        raise ValueError(f"placement is {placement!r}; expected one of {PLACEMENTS}")
    theta = math.radians(float(slope_angle_deg))
    if not 0.0 < theta < math.pi / 2:
        raise ValueError(f"slope_angle_deg is {slope_angle_deg}; expected in (0, 90)")
    lx = float(box[0])
    height = as_positive(BASE_HEIGHT[placement] if base_height is None else base_height,
                         "base_height")
    tan = math.tan(theta)
    if placement == "lying":
        gap = as_positive(CLEARANCE["lying"] if clearance is None else clearance, "clearance")
        standoff = as_nonnegative(standoff, "standoff")
        # the floor centre (x, h) at distance gap + standoff from y = -(x - xt) tan(theta)
        # along the unit normal (sin, cos): (x - xt) sin + h cos = gap + standoff. Written to
        # 10 um (the 5 mm gap to 0.2 %), as the scenario files give it.
        x0 = round(transition_x + (gap + standoff - height * math.cos(theta)) / math.sin(theta), 5)
        out = Placement("lying", -float(slope_angle_deg), np.array([x0, height, 0.0]), gap,
                        standoff)
        if out.along_slope(slope_angle_deg, transition_x) - lx / 2 <= 0.0:
            raise ValueError(f"the box ({lx} m long) lying on the {slope_angle_deg} degree "
                             f"slope at {height} m reaches past the break in slope; raise "
                             "base_height")
        return out
    if placement == "upright":
        gap = as_positive(CLEARANCE["upright"] if clearance is None else clearance, "clearance")
        if height <= gap:
            raise ValueError(f"base_height ({height} m) must exceed clearance ({gap} m): the "
                             "floor stands above the slope")
        x0 = transition_x + lx / 2 - (height - gap) / tan
        if x0 + lx / 2 > transition_x:
            raise ValueError(f"the box ({lx} m long) standing on the {slope_angle_deg} degree "
                             f"slope at {height} m reaches past the break in slope; raise "
                             "base_height")
    else:
        if clearance is not None:
            raise ValueError("clearance is for the lying and upright placements; above the "
                             "slope the floor's height is drop_height")
        gap = as_positive(drop_height, "drop_height")
        if height <= gap:
            raise ValueError(f"base_height ({height} m) must exceed drop_height ({gap} m): the "
                             "floor is above the slope")
        x0 = transition_x - (height - gap) / tan
    # The box's upslope end must stay clear of the slope.
    if height <= -(x0 - lx / 2 - transition_x) * tan:
        raise ValueError(f"the box ({lx} m long) cuts the {slope_angle_deg} degree slope; raise "
                         "drop_height or base_height")
    return Placement(placement, 0.0, np.array([x0, height, 0.0]), gap)


def release_walls(release: str, placement: str) -> tuple:
    """The box walls removed at t = 0 by ``release`` (:data:`RELEASES`; None: the placement's
    :data:`DEFAULT_RELEASE`), checked against the placement."""
    release = DEFAULT_RELEASE[placement] if release is None else release
    if release not in RELEASES:
        raise ValueError(f"release is {release!r}; expected one of {tuple(RELEASES)}")
    if placement == "lying" and release == "floor":
        raise ValueError("release 'floor' keeps the downslope face of a lying box, which then "
                         "holds the mass on the slope; expected 'all' or 'gate'")
    return release, RELEASES[release]
