"""Regenerate LIGGGHTS' usual layout in this folder (see ../README.md): a ``log.liggghts`` and,
below it, ``post/dump<step>.liggghts``, one ``dump custom`` file a step, as

    dump dmp all custom 500 post/dump*.liggghts id type x y z vx vy vz fx fy fz omegax omegay ...

writes them (the ``*`` replaced by the step, not zero-padded). Written from scratch in that
format (LIGGGHTS' own examples are GPL-licensed), with values chosen so that the expected
results can be derived by hand (tests/flowpost/test_series.py):

- 12 spheres of radius 2 mm and density 2500 kg/m^3 on a 4 x 3 lattice of 5 mm, all moving at
  vx = 0.5 m/s (time = step x 1e-5 s);
- step 0: no particle yet (LIGGGHTS dumps before ``fix insert/pack`` inserts anything); step
  500: ids 1 .. 8 inserted; step 1000: ids 9 .. 12 too; step 2000: ids 1 and 2 deleted (left the
  domain); the rows of a frame are not in id order (LIGGGHTS writes them in its atom map's
  order);
- the log sets ``timestep ${dt}`` and echoes it substituted, ``timestep 1e-05``.

    python tests/data/other-codes/liggghts-post/make_post.py [FOLDER]
"""

import pathlib
import sys

import numpy as np

LOG = """LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2018-02-06-12:27:22 by user, git commit unknown)
# a chute, particles inserted at the top
atom_style	granular
atom_modify	map array
boundary	f f f
newton		off
communicate	single vel yes
units		si
variable	dt equal 0.00001
region		reg block -0.05 0.2 -0.05 0.05 0 0.1 units box
create_box	1 reg
Created orthogonal box = (-0.05 -0.05 0) to (0.2 0.05 0.1)
  1 by 1 by 1 MPI processor grid
neighbor	0.002 bin
neigh_modify	delay 0
timestep	${dt}
timestep	1e-05
fix		gravi all gravity 9.81 vector 0.0 0.0 -1.0
dump		dmp all custom 500 post/dump*.liggghts id type x y z vx vy vz fx fy fz omegax \
omegay omegaz radius mass
run		2000
Setting up run at Wed Feb  7 10:00:00 2018

Memory usage per processor = 4.22 Mbytes
    Step    Atoms         KinEng            CPU
       0        0              0              0
    1000       12  0.00012566371    0.021341991
    2000       10  0.00010471976    0.043112907
Loop time of 0.0431129 on 1 procs for 2000 steps with 10 atoms
"""

RADIUS = 0.002
DENSITY = 2500.0
STEPS = (0, 500, 1000, 1500, 2000)


def present(step: int) -> list[int]:
    """The ids in the frame at ``step``."""
    if step == 0:
        return []
    if step == 500:
        return list(range(1, 9))
    if step < 2000:
        return list(range(1, 13))
    return list(range(3, 13))


def main(folder=None):
    folder = pathlib.Path(folder) if folder else pathlib.Path(__file__).parent
    post = folder / "post"
    post.mkdir(parents=True, exist_ok=True)
    (folder / "log.liggghts").write_text(LOG)
    mass = DENSITY * 4.0 / 3.0 * np.pi * RADIUS**3
    columns = "id type x y z vx vy vz fx fy fz omegax omegay omegaz radius mass"
    for step in STEPS:
        t = step * 1e-5
        ids = present(step)
        ids = ids[1::2] + ids[0::2]                    # the atom map's order, not the ids'
        with open(post / f"dump{step}.liggghts", "w") as fh:
            fh.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(ids)}\n"
                     "ITEM: BOX BOUNDS ff ff ff\n-5.0000000000000003e-02 2.0000000000000001e-01\n"
                     "-5.0000000000000003e-02 5.0000000000000003e-02\n0.0000000000000000e+00 "
                     f"1.0000000000000001e-01\nITEM: ATOMS {columns}\n")
            for i in ids:
                x = 0.005 * ((i - 1) % 4) + 0.5 * t
                y = 0.005 * ((i - 1) // 4) - 0.005
                fh.write(f"{i} 1 {x:g} {y:g} {RADIUS:g} 0.5 0 0 0 0 {-mass * 9.81:g} 0 0 0 "
                         f"{RADIUS:g} {mass:.10g}\n")


if __name__ == "__main__":
    main(*sys.argv[1:])
