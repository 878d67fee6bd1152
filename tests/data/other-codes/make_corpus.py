"""Regenerate the small files of other codes in this folder (see README.md).

The originals that prompted them (LIGGGHTS-PUBLIC examples, PyGran's test data, MDAnalysis's test
files) are under licences (GPL) that a BSD project cannot redistribute, so each file here is
written from scratch in that code's exact output format, with values chosen so that the expected
results can be derived by hand (tests/flowpost/test_other_codes.py).

    python tests/data/other-codes/make_corpus.py [FOLDER]
"""

import pathlib
import sys

import numpy as np


def liggghts_chute(folder: pathlib.Path) -> None:
    """LIGGGHTS 3.x ``dump custom`` as in its examples (``dump dmp all custom 1000 post/dump.chute
    id type type x y z ix iy iz vx vy vz fx fy fz omegax omegay omegaz radius``, here with
    ``mass``; the duplicated ``type`` column is what the examples write), with the empty frame
    LIGGGHTS writes before ``fix insert/pack`` has inserted anything, and the ``log.liggghts``
    that states the time step. 27 spheres of radius 2 mm on a 3 x 3 x 3 lattice of 5 mm, all
    moving at vx = 0.5 m/s, gravity along -z."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "log.liggghts").write_text(
        "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2018-02-06)\n"
        "atom_style\tgranular\natom_modify\tmap array\nboundary\tf f f\nnewton\toff\n"
        "communicate\tsingle vel yes\nunits\t\tsi\n"
        "region\t\treg block -0.1 0.3 -0.05 0.05 0 0.1 units box\n"
        "create_box\t1 reg\nneighbor\t0.002 bin\nneigh_modify\tdelay 0\n"
        "timestep\t0.00001\n"
        "fix\t\tgravi all gravity 9.81 vector 0.0 0.0 -1.0\n"
        "dump\t\tdmp all custom 1000 dump.chute id type type x y z ix iy iz vx vy vz fx fy fz "
        "omegax omegay omegaz radius mass\n"
        "run\t\t3000\n")
    columns = ("id type type x y z ix iy iz vx vy vz fx fy fz omegax omegay omegaz radius "
               "mass")
    lattice = np.array([(i, j, k) for k in range(3) for j in range(3) for i in range(3)]) * 5e-3
    mass = 2500.0 * 4.0 / 3.0 * np.pi * 0.002**3
    with open(folder / "dump.chute", "w") as fh:
        for frame, step in enumerate((0, 1000, 2000, 3000)):
            n = 0 if frame == 0 else len(lattice)
            fh.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\n"
                     "ITEM: BOX BOUNDS ff ff ff\n-1.0000000000000001e-01 3.0000000000000004e-01\n"
                     "-5.0000000000000003e-02 5.0000000000000003e-02\n0.0000000000000000e+00 "
                     f"1.0000000000000001e-01\nITEM: ATOMS {columns}\n")
            for a in range(n):
                x, y, z = lattice[a] + [0.5 * step * 1e-5, 0.0, 0.002]
                fh.write(f"{a + 1} 1 1 {x:g} {y:g} {z:g} 0 0 0 0.5 0 0 0 0 {-mass * 9.81:g} "
                         f"0 0 0 0.002 {mass:.10g}\n")


def lammps_real(folder: pathlib.Path) -> None:
    """LAMMPS ``dump custom`` with ``dump_modify units yes time yes`` (an ``ITEM: UNITS`` and an
    ``ITEM: TIME`` before each frame) in ``units real``: Å, fs, g/mol, Å/fs. Two atoms of 39.948
    g/mol (argon), each moving at vx = 0.002 Å/fs = 200 m/s."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "dump.argon", "w") as fh:
        for step in (0, 500, 1000):
            t = step * 2.0                       # timestep 2 fs
            fh.write(f"ITEM: UNITS\nreal\nITEM: TIME\n{t:g}\nITEM: TIMESTEP\n{step}\n"
                     "ITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 40\n0 40\n0 40\n"
                     "ITEM: ATOMS id type element mass x y z vx vy vz\n")
            for a, (x, y, z) in enumerate(((10.0, 20.0, 5.0), (12.0, 20.0, 5.0))):
                fh.write(f"{a + 1} 1 Ar 39.948 {x + 0.002 * t:g} {y:g} {z:g} 0.002 0 0\n")


def h5md_nm_ps(folder: pathlib.Path) -> None:
    """H5MD 1.1 in the layout MDAnalysis's ``H5MDWriter`` and GROMACS write: ``/h5md`` with
    author and creator, ``/particles/trajectory`` with ``box`` (edges, nm), ``position`` (nm),
    ``velocity`` (nm ps-1), ``time`` in ps and ``unit`` attributes as fixed-length strings. Three
    particles 1 nm apart along x, moving at vx = 2 nm/ps = 2000 m/s, frames 0.5 ps apart."""
    import h5py

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "trajectory.h5md"
    pos = np.array([[[0.0, 1.0, 1.0], [1.0, 1.0, 1.0], [2.0, 1.0, 1.0]]]) + \
        np.array([0.0, 1.0, 2.0])[:, None, None] * [[1.0, 0.0, 0.0]]
    with h5py.File(path, "w", track_order=True) as f:
        h5md = f.create_group("h5md")
        h5md.attrs["version"] = np.array([1, 1], dtype=np.int32)
        h5md.create_group("author").attrs["name"] = np.bytes_(b"John Doe")
        creator = h5md.create_group("creator")
        creator.attrs["name"] = np.bytes_(b"MDAnalysis")
        creator.attrs["version"] = np.bytes_(b"2.7.0")
        g = f.create_group("particles/trajectory")
        box = g.create_group("box")
        box.attrs["dimension"] = np.int32(3)
        box.attrs["boundary"] = np.array([b"periodic"] * 3)
        edges = box.create_group("edges")
        edges["value"] = np.tile(np.diag([10.0, 10.0, 10.0]), (3, 1, 1))
        edges["value"].attrs["unit"] = np.bytes_(b"nm")
        for name, value, unit in (("position", pos, b"nm"),
                                  ("velocity", np.broadcast_to([2.0, 0.0, 0.0], pos.shape),
                                   b"nm ps-1")):
            e = g.create_group(name)
            e["value"] = value
            e["value"].attrs["unit"] = np.bytes_(unit)
            e["step"] = np.array([0, 250, 500], dtype=np.int32)
            e["time"] = np.array([0.0, 0.5, 1.0], dtype=np.float32)
            e["time"].attrs["unit"] = np.bytes_(b"ps")


def main(folder=None):
    folder = pathlib.Path(folder) if folder else pathlib.Path(__file__).parent
    liggghts_chute(folder / "liggghts-chute")
    lammps_real(folder / "lammps-real")
    h5md_nm_ps(folder / "h5md-nm-ps")


if __name__ == "__main__":
    main(*sys.argv[1:])
