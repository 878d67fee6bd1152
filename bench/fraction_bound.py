"""How much of each particle's solid-fraction envelope no shared triangulation can supply.

The per-particle solid fraction (paper, eq. A1; :func:`flowpost.solid_fraction`) needs, for each
particle i, the volume of the alpha complex of C_i, the corners of i and its 50 nearest
particles: the tetrahedra of the Delaunay triangulation DT(C_i) with circumradius < alpha. A
tetrahedron of the whole cloud's DT(P) whose four corners all lie in C_i is one of DT(C_i) (its
circumsphere is empty of P, so of C_i), so that part of each envelope could be read from one
triangulation of the frame. The rest of DT(C_i) exists in no triangulation of the frame: its
circumspheres hold corners of particles outside the neighbourhood. Any exact method has to build
those tetrahedra particle by particle.

This script counts them on the reference's own packing (6,300 bricks, the lying start of
examples/reference.toml: a real, dense packing), with Qhull (scipy) for every triangulation:

- ``alpha_tets``: tetrahedra of DT(C_i) with radius < alpha (the ones eq. A1 sums), per particle;
- ``unique_tets``: those of them that are not tetrahedra of DT(P), per particle, and their share of
  the envelope's volume;
- ``distinct_tets``: the same, each tetrahedron counted once over all the neighbourhoods whose
  triangulation holds it (weight 1 / their number, found by the empty-sphere test): what a method
  that shares every tetrahedron between neighbourhoods still has to build, per particle;
- ``frame_tets``: tetrahedra of DT(P) with radius < alpha, per particle: what the envelope of the
  whole frame (``flowpost.alpha_shape``) builds for each particle.

``distinct_tets / frame_tets`` is then a lower bound on how many times the envelope's output an
exact solid fraction must construct, whatever it shares between neighbourhoods (the frame's own
tetrahedra counted as free).

    python bench/fraction_bound.py                      # 200 particles drawn with a fixed seed
    python bench/fraction_bound.py --sample 1000 --json bound.json
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from flowpost.data import BRICK_SIZE, brick_corners

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKING = ROOT / "examples" / "packings" / "state-6300-shallow-seed0.npz"


def circumsphere(points: np.ndarray, simplices: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Circumcentre, circumradius and |volume| of each tetrahedron (vectorised, float64)."""
    a = points[simplices[:, 0]]
    e = points[simplices[:, 1:]] - a[:, None, :]        # (K, 3, 3): edges from vertex 0
    rhs = 0.5 * (e ** 2).sum(axis=2)                      # |e_k|^2 / 2
    det = np.linalg.det(e)
    flat = np.abs(det) < 1e-14 * np.max(np.abs(e)) ** 3
    centre = np.full((len(e), 3), np.inf)
    centre[~flat] = np.linalg.solve(e[~flat], rhs[~flat][..., None])[..., 0]
    return centre + a, np.linalg.norm(centre, axis=1), np.abs(det) / 6.0


def keys(simplices: np.ndarray) -> np.ndarray:
    """One int64 per tetrahedron: its four vertex ids, sorted, 16 bits each (ids < 65,536)."""
    s = np.sort(simplices, axis=1).astype(np.int64)
    if s.size and s.max() >= 1 << 16:
        raise ValueError(f"keys: vertex ids up to {s.max()}; expected < 65536")
    return (s[:, 0] << 48) | (s[:, 1] << 32) | (s[:, 2] << 16) | s[:, 3]


def shared_weight(tet_bricks: np.ndarray, inside_bricks: list[np.ndarray],
                  member: np.ndarray) -> tuple[np.ndarray, int]:
    """For each tetrahedron, 1 / the number of neighbourhoods whose triangulation has it.

    A tetrahedron T is one of DT(C_j) exactly when its vertices are in C_j and no point of C_j
    lies strictly inside its circumsphere (the empty-sphere property; the corners of a real
    packing are in general position). ``member[b, j]`` says whether brick b is in particle j's
    neighbourhood, so T is in DT(C_j) when all of T's bricks and none of the bricks with a corner
    inside its sphere are members of j's. Summing the weights over one neighbourhood's
    tetrahedra counts each tetrahedron once over all the neighbourhoods that share it.
    Returns the weights and how many tetrahedra found no neighbourhood (0 unless the tolerance of
    the strict inside test misjudged a corner on a sphere).
    """
    weights = np.empty(len(tet_bricks))
    lost = 0
    for k, (tb, inside) in enumerate(zip(tet_bricks, inside_bricks, strict=True)):
        holds = member[tb].all(axis=0)
        if len(inside):
            holds &= ~member[inside].any(axis=0)
        count = int(holds.sum())
        lost += count == 0
        weights[k] = 1.0 / max(count, 1)
    return weights, lost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sample", type=int, default=200, help="particles to examine (default 200)")
    ap.add_argument("--neighbours", type=int, default=50, help="n_v of eq. A1 (default 50)")
    ap.add_argument("--alpha", type=float, default=0.05, help="alpha, m (default 0.05)")
    ap.add_argument("--json", type=pathlib.Path, help="write the figures here too")
    args = ap.parse_args()

    state = np.load(PACKING)
    centres = state["position"]
    corners = brick_corners(centres, state["orientation"], BRICK_SIZE)
    n = len(centres)
    points = corners.reshape(-1, 3)

    t0 = time.perf_counter()
    whole = Delaunay(points)
    _, r_whole, _ = circumsphere(points, whole.simplices)
    frame_alpha = int((r_whole < args.alpha).sum())
    whole_keys = np.sort(keys(whole.simplices))
    t_whole = time.perf_counter() - t0

    _, nb = cKDTree(centres).query(centres, k=args.neighbours + 1)
    member = np.zeros((n, n), dtype=bool)       # member[b, j]: brick b in j's neighbourhood
    member[nb.ravel(), np.repeat(np.arange(n), nb.shape[1])] = True
    corner_tree = cKDTree(points)
    rng = np.random.default_rng(20120216)
    sample = rng.choice(n, size=min(args.sample, n), replace=False)
    alpha_tets, unique_tets, unique_share, distinct_tets, lost = [], [], [], [], 0
    t0 = time.perf_counter()
    for i in sample:
        ids = (nb[i][:, None] * 8 + np.arange(8)).ravel()   # global corner ids of C_i
        local = Delaunay(points[ids])
        centre, r, vol = circumsphere(points[ids], local.simplices)
        inside = r < args.alpha
        glob = ids[local.simplices[inside]]
        new = ~np.isin(keys(glob), whole_keys, assume_unique=False)
        # the bricks with a corner strictly inside each new tetrahedron's circumsphere
        balls = corner_tree.query_ball_point(centre[inside][new], r[inside][new] * (1 - 1e-9))
        inside_bricks = [np.unique(np.asarray(c, dtype=np.int64) // 8) for c in balls]
        w, lost_i = shared_weight(glob[new] // 8, inside_bricks, member)
        lost += lost_i
        distinct_tets.append(float(w.sum()))
        alpha_tets.append(int(inside.sum()))
        unique_tets.append(int(new.sum()))
        unique_share.append(float(vol[inside][new].sum() / vol[inside].sum()))
    t_local = (time.perf_counter() - t0) / len(sample)

    out = {
        "packing": str(PACKING.relative_to(ROOT)), "particles": n, "corners": len(points),
        "neighbours": args.neighbours, "alpha_m": args.alpha, "sample": len(sample),
        "frame_alpha_tets_per_particle": frame_alpha / n,
        "alpha_tets_per_particle_mean": float(np.mean(alpha_tets)),
        "unique_tets_per_particle_mean": float(np.mean(unique_tets)),
        "unique_tets_per_particle_min": int(np.min(unique_tets)),
        "unique_volume_share_mean": float(np.mean(unique_share)),
        "bound_unique_over_frame": float(np.mean(unique_tets)) / (frame_alpha / n),
        "distinct_tets_per_particle_mean": float(np.mean(distinct_tets)),
        "bound_distinct_over_frame": float(np.mean(distinct_tets)) / (frame_alpha / n),
        "tets_in_no_neighbourhood": lost,
        "qhull_whole_s": t_whole, "qhull_per_neighbourhood_s": t_local,
    }
    print(f"{n} bricks, {len(points)} corners; {len(sample)} neighbourhoods of "
          f"{args.neighbours + 1} bricks, alpha {args.alpha} m")
    print(f"  the frame's envelope: {out['frame_alpha_tets_per_particle']:.1f} tetrahedra a particle")
    print(f"  one neighbourhood's envelope: {out['alpha_tets_per_particle_mean']:.0f} tetrahedra, "
          f"{out['unique_tets_per_particle_mean']:.0f} of them in no tetrahedron of the frame's "
          f"triangulation (min {out['unique_tets_per_particle_min']}; "
          f"{100 * out['unique_volume_share_mean']:.0f} % of its volume)")
    print(f"  shared between the neighbourhoods that hold them: {out['distinct_tets_per_particle_mean']:.0f}"
          f" distinct tetrahedra a particle ({lost} found in no neighbourhood)")
    print(f"  lower bound for an exact solid fraction: {out['bound_distinct_over_frame']:.1f}x "
          f"the tetrahedra the frame's envelope builds ({out['bound_unique_over_frame']:.1f}x unshared)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
