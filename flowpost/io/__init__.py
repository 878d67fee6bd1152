"""Run files: the H5MD 1.1 profile of DESIGN.md §4, its writer and its lazy reader."""

from flowpost.io.reader import Frame, Run, open_run
from flowpost.io.schema import (
    CONTACT_CLASSES,
    DISSIPATION_COLUMNS,
    ENERGY_NAMES,
    SCHEMA_VERSION,
    RunFileError,
    ShapeRecord,
    box_shape,
)
from flowpost.io.writer import RunWriter

__all__ = [
    "CONTACT_CLASSES",
    "DISSIPATION_COLUMNS",
    "ENERGY_NAMES",
    "SCHEMA_VERSION",
    "Frame",
    "Run",
    "RunFileError",
    "RunWriter",
    "ShapeRecord",
    "box_shape",
    "open_run",
]
