"""The dissipation of each run per brick, beside the energy each brick brings (docs/validation.md).

A share of the dissipation is a ratio: it moves when its numerator (the joules a mode takes) or
its denominator (the joules the run releases) moves. This script takes them apart for the runs
whose headline JSON (``reference_full.py``'s output) records the total, ``dissipated_final``:
per brick, in mJ, the energy released (the dissipation at the end, which closes the energy
balance to ``energy_residual``), and what brick-substrate friction, brick-substrate collisions,
brick-brick friction, brick-brick collisions and the box's walls took of it. Then:

- ``drop``: the fall of the bricks' centre of mass, ``E / (N m g)`` (m);
- ``travel``: its horizontal travel, ``drop / tan(phi_CM)`` (m), with the deposit's travel angle
  ``travel_angle_deg`` (the deposit's bricks: all but the few evicted);
- ``k``: brick-substrate friction over ``mu_BS N m g * travel``, the friction of the same mass
  sliding that far under its own weight alone. On a planar slope and plane a sliding block's
  friction work is ``mu m g cos(theta) s = mu m g dx`` on either plane, so k = 1 is a rigid
  block; k > 1 is extra normal load on the base (the turn at the break, landings), k < 1 bricks
  that do not press on the base with their whole weight. So the brick-substrate friction share
  is ``k mu_BS travel / drop = k mu_BS / tan(phi_CM)``: k is that share times
  ``tan(phi_CM) / mu_BS``.

A file may also hold a list of runs (the reduced readings' JSON, rows with the same keys); each
row is a line. Usage (from the repository root)::

    python examples/results/energy_per_brick.py examples/results/depth-0.25.json \\
        examples/results/reference.json --mu 0.46

``--mu`` is the runs' brick-substrate mu* (Table 1: 0.46; case A: 0.6, give it its own call).
The brick's mass is ``flowpost.engine.dem.shapes.brick()``'s (Table 1's brick, 1,700 kg/m^3).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib

from flowpost.engine.dem.shapes import brick

G = 9.81
MODES = (("bs_tangential", "BS fric."), ("bs_normal", "BS coll."),
         ("bb_tangential", "BB fric."), ("bb_normal", "BB coll."))


def per_brick(metrics: dict, mass: float, mu: float) -> dict:
    """mJ per brick of each mode and of the energy released; drop, travel (m) and k."""
    for key in ("dissipated_final", "n_particles", "travel_angle_deg"):
        if key not in metrics:
            raise SystemExit(f"the JSON has no {key!r}; expected reference_full.py's output")
    n = metrics["n_particles"]
    released = metrics["dissipated_final"] / n          # J per brick
    row = {"released_mj": 1e3 * released}
    for key, _ in MODES:
        row[f"{key}_mj"] = 1e3 * released * metrics[f"share_{key}"]
    row["box_mj"] = 1e3 * released * (metrics.get("share_box_tangential", 0.0)
                                      + metrics.get("share_box_normal", 0.0))
    row["drop_m"] = released / (mass * G)
    row["travel_m"] = row["drop_m"] / math.tan(math.radians(metrics["travel_angle_deg"]))
    row["k"] = released * metrics["share_bs_tangential"] / (mu * mass * G * row["travel_m"])
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=pathlib.Path,
                    help="reference_full.py JSON files, or lists of such rows")
    ap.add_argument("--mu", type=float, default=0.46, help="brick-substrate mu* (default 0.46)")
    args = ap.parse_args(argv)
    mass = brick().mass
    print(f"brick mass {1e3 * mass:.3f} g; mJ per brick\n")
    head = ["run", "bricks", "released"] + [label for _, label in MODES] + [
        "box", "drop, m", "travel, m", "phi_CM", "k"]
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    for path in args.runs:
        data = json.loads(path.read_text())
        runs = data if isinstance(data, list) else [data]
        for i, metrics in enumerate(runs):
            row = per_brick(metrics, mass, args.mu)
            label = path.stem if len(runs) == 1 else f"{path.stem} [{i}]"
            cells = [label, f"{metrics['n_particles']:,}", f"{row['released_mj']:.1f}"]
            cells += [f"{row[f'{key}_mj']:.1f}" for key, _ in MODES]
            cells += [f"{row['box_mj']:.1f}", f"{row['drop_m']:.3f}", f"{row['travel_m']:.3f}",
                      f"{metrics['travel_angle_deg']:.1f}", f"{row['k']:.2f}"]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
