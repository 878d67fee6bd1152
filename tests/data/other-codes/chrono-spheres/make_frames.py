"""Write the DEM-Engine sphere files of this folder: ``python make_frames.py``.

No DEM-Engine output file is published in a public repository, so these are written here, byte
for byte as DEM-Engine's ``DEMDynamicThread::writeSpheresAsCsv`` (src/DEM/dT.cpp) writes them:
the header's columns in its order, each value a C++ ``float`` sent to an ``std::ostringstream``
of default precision (``%g``, 6 significant digits, ``-0`` for a negative zero), rows ending in
``\\n``, no index column.

The motion is chosen to be derived by hand: six spheres in free flight (no contact: they are
0.2 m apart and move less than 0.01 m in 0.02 s) under DEME's usual gravity (0, 0, -9.81) m/s^2,
written every 0.01 s, so that in frame k (t = 0.01 k s)

    position = p0 + v0 t + g t^2 / 2,    velocity = v0 + g t,

with constant angular velocities (free flight: no torque).

- ``full/DEMdemo_output_000{0,1,2}.csv``: ``SetOutputContent({"QUAT", "ABSV", "VEL", "ANG_VEL",
  "FAMILY"})``, header ``X,Y,Z,r,absv,v_x,v_y,v_z,w_x,w_y,w_z,family``;
- ``default/DEMdemo_output_000{0,1}.csv``: DEME's default content (QUAT | ABSV), header
  ``X,Y,Z,r,absv``.
"""

import pathlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
GRAVITY = np.array([0.0, 0.0, -9.81])
FRAME_INTERVAL = 0.01
P0 = np.array([[0.0, 0.0, 0.5], [0.2, 0.0, 0.5], [0.4, 0.0, 0.5],
               [0.0, 0.2, 0.6], [0.2, 0.2, 0.6], [0.4, 0.2, 0.6]])
V0 = np.array([[0.1, 0.0, 0.0], [0.0, -0.05, 0.2], [-0.1, 0.1, 0.0],
               [0.0, 0.0, -0.3], [0.05, 0.05, 0.05], [0.0, 0.0, 0.0]])
RADIUS = np.array([0.01, 0.012, 0.015, 0.01, 0.012, 0.015])
OMEGA = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 0.0], [0.0, -3.0, 0.0],
                  [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [-0.5, 0.0, 0.25]])
FAMILY = np.array([0, 0, 0, 1, 1, 1])


def _g(x) -> str:
    """A C++ float as ``std::ostream << float`` writes it at the default precision."""
    return f"{float(np.float32(x)):g}"


def frame_text(k: int, full: bool) -> str:
    t = FRAME_INTERVAL * k
    position = (P0 + V0 * t + 0.5 * GRAVITY * t**2).astype(np.float32)
    velocity = (V0 + GRAVITY * t).astype(np.float32)
    header = "X,Y,Z,r,absv"
    if full:
        header += ",v_x,v_y,v_z,w_x,w_y,w_z,family"
    rows = [header]
    for i in range(len(P0)):
        v = velocity[i]
        speed = np.float32(np.sqrt(np.float32(v @ v)))    # DEME's length() of a float3
        values = [*position[i], RADIUS[i], speed]
        if full:
            values += [*v, *OMEGA[i]]
        row = ",".join(_g(x) for x in values)
        if full:
            row += f",{FAMILY[i]}"
        rows.append(row)
    return "\n".join(rows) + "\n"


def main(root=HERE):
    for folder, full, n in (("full", True, 3), ("default", False, 2)):
        out = pathlib.Path(root) / folder
        out.mkdir(parents=True, exist_ok=True)
        for k in range(n):
            (out / f"DEMdemo_output_{k:04d}.csv").write_text(frame_text(k, full))


if __name__ == "__main__":
    main()
