"""Run files: the H5MD 1.1 profile of docs/schema.md, its writer and its lazy reader, and readers
of other codes' output (LAMMPS/LIGGGHTS dumps, H5MD).

Layers, each importing only those before it: ``wording`` (how messages name the readers'
parameters) -> ``schema`` (names, shapes, errors) -> ``hdf5`` (safe opening, frame counts,
attributes) -> ``run`` (:class:`Run`, :class:`Frame`) -> ``readers`` (flowpost, h5md, lammps) ->
``open`` (:func:`open_run`); ``writer`` stands on ``schema`` and ``hdf5``.
"""

from flowpost.io.open import open_run
from flowpost.io.readers.flowpost import FlowpostRun
from flowpost.io.run import Frame, Run, parse_axes
from flowpost.io.schema import (
    CONTACT_CLASSES,
    DISSIPATION_COLUMNS,
    ENERGY_NAMES,
    SCHEMA_VERSION,
    RunFileError,
    ShapeRecord,
    box_shape,
)
from flowpost.io.writer import RunFileBusy, RunWriter, run_lock

__all__ = [
    "CONTACT_CLASSES",
    "DISSIPATION_COLUMNS",
    "ENERGY_NAMES",
    "SCHEMA_VERSION",
    "FlowpostRun",
    "Frame",
    "Run",
    "RunFileError",
    "RunWriter",
    "RunFileBusy",
    "run_lock",
    "ShapeRecord",
    "box_shape",
    "open_run",
    "parse_axes",
]
