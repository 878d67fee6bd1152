"""What a reader of per-frame particle tables gives :class:`flowpost.io.readers.series.SeriesRun`.

Most DEM codes write particles as tables: one file a frame (LIGGGHTS ``post/dump*.liggghts``,
Yade's ``*spheres.<iter>.vtu``, Chrono's ``DEMdemo_output_0004.csv``, Rockable's ``conf12``) or
many frames in one file (MercuryDPM's ``.data``). A reader of such a format is a :class:`Source`:
it recognises its files by their content (:meth:`Source.sniff`), lists the frames a file holds
with what it records of their step and time (:meth:`Source.frames`, cheap: no particle values)
and reads one frame's table (:meth:`Source.read`). :class:`~flowpost.io.readers.series.SeriesRun`
does the rest once for every format: it orders the frames of a series, matches particles by id
(or by order where a format has none), turns steps into times, remaps axes and gives the
:class:`flowpost.io.Run` interface the analyses use.

Units: a source returns SI values (m, s, kg, m/s, rad/s) where its format states its units, and
the file's own numbers otherwise (DEM codes' files are most often SI; a source says which in
:attr:`Source.units_note`).
"""

from __future__ import annotations

import pathlib
from typing import NamedTuple

import numpy as np

__all__ = ["FrameData", "FrameInfo", "Source"]


class FrameInfo(NamedTuple):
    """One frame of a file, as far as it is known without reading its particles.

    Attributes
    ----------
    file : pathlib.Path
        The file that holds the frame.
    key : int
        Which frame of the file it is (0 for a file of one frame; the block's index in a
        MercuryDPM ``.data`` file; a byte offset where that is cheaper to seek).
    step : int or None
        The time step the file records for the frame (``None``: it records none).
    time : float or None, s
        The time the file records for the frame (``None``: it records none).
    n : int
        Number of particles in the frame (walls excluded).
    where : str
        Where in the file the frame starts (``"line 12"``), for error messages; ``""`` for a
        whole file.
    """

    file: pathlib.Path
    key: int
    step: int | None
    time: float | None
    n: int
    where: str = ""


class FrameData(NamedTuple):
    """One frame's particles (walls excluded), in the file's own axes. Each array has one row
    per particle in the file's order; ``None`` where the format (or this file) has no such
    column.

    Attributes
    ----------
    position : (n, 3) ndarray of float, m
        Centres (of mass, for polyhedra).
    id : (n,) ndarray of int64 or None
        The code's particle ids, unique within the frame.
    velocity : (n, 3) ndarray of float, m/s, or None
    angular_velocity : (n, 3) ndarray of float, rad/s, or None
    orientation : (n, 4) ndarray of float or None
        Unit quaternions (w, x, y, z), body frame to lab frame.
    radius : (n,) ndarray of float, m, or None
        Sphere radii (for spheres); for polyhedra the shapes carry the size.
    mass : (n,) ndarray of float, kg, or None
    shape : (n,) ndarray of int64 or None
        Index of each particle's shape in :meth:`Source.shapes` (polyhedra); ``None`` for spheres.
    """

    position: np.ndarray
    id: np.ndarray | None = None
    velocity: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None
    orientation: np.ndarray | None = None
    radius: np.ndarray | None = None
    mass: np.ndarray | None = None
    shape: np.ndarray | None = None


class Source:
    """A reader of one format of particle tables; subclass it, one module per format in
    :mod:`flowpost.io.readers`, and list the instance in ``flowpost.io.readers.series.SOURCES``.

    Every method raises :class:`flowpost.io.RunFileError` naming the file, the place in it and
    what was expected when a file does not follow the format (truncated, corrupt, missing
    columns).
    """

    #: short name, e.g. ``"vtk"``, ``"mercurydpm-data"``, ``"chrono-csv"``, ``"rockable-conf"``
    name: str = ""
    #: what ``flowpost info`` calls the files, e.g. ``"VTK XML unstructured grid (.vtu)"``
    label: str = ""

    def sniff(self, path: pathlib.Path, head: bytes) -> bool:
        """Whether ``path`` (whose first 4,096 bytes are ``head``) is a file of this format, by
        content; the file's name may only break ties between formats of the same content."""
        raise NotImplementedError

    def role(self, path: pathlib.Path) -> str:
        """``"particles"`` or ``"walls"`` (Yade's ``*facets.*.vtu``, MercuryDPM's
        ``*Wall_*.vtu``): a series picks its particle files, never reads walls as particles."""
        return "particles"

    def frames(self, path: pathlib.Path) -> list[FrameInfo]:
        """The frames ``path`` holds, in the file's order (one for most formats)."""
        raise NotImplementedError

    def read(self, info: FrameInfo) -> FrameData:
        """The particles of one frame listed by :meth:`frames`."""
        raise NotImplementedError

    def shapes(self, path: pathlib.Path) -> list | None:
        """The :class:`flowpost.io.ShapeRecord` list that :attr:`FrameData.shape` indexes (a
        Rockable ``.shp`` library), or ``None`` for spheres."""
        return None

    def units_note(self, path: pathlib.Path) -> str:
        """Which units the values are in when the format does not state them (``""``: SI)."""
        return ""

    def members(self, path: pathlib.Path) -> list:
        """The files that ``path`` reads through (a ``.pvd``'s data sets, a ``.pvtu``'s
        pieces): a folder's series leaves them out, ``path`` stands for them."""
        return []

    def keeps_order(self, path: pathlib.Path) -> bool:
        """Whether a particle keeps its row from file to file where the files hold no ids (a
        series of files without ids and without a kept order cannot match its particles)."""
        return True

    def notes(self, path: pathlib.Path) -> list:
        """What a user should know about how ``path`` was read (walls left out, units), one
        sentence each; ``flowpost info`` shows them."""
        return []

    def energies(self, path: pathlib.Path):
        """The energies the code wrote beside ``path`` (MercuryDPM's ``.ene``) as an
        xarray.Dataset over ``time`` (s) in J, named as :data:`flowpost.io.ENERGY_NAMES` where
        they mean the same; ``None`` when there are none."""
        return None
