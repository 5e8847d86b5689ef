#!/usr/bin/env python3
"""Vectorized numpy reference of the simulator's Godunov scheme (no AVs), for comparison
with `vsl bench simulator` (src/model/bench_simulator.cc): same roads (3 km, gamma 30 m/s,
rho_max 0.4 veh/m, CFL 0.9, free boundaries), all roads stepped together as one 2-D array.
Scheme: Greenshields flux in demand/supply form (Lebacque 1996), Godunov face fluxes
min(D_{j-1}, S_j), conservative update. Prints cell_updates_per_s=<value>.

Needs numpy (Debian: python3-numpy, e.g. /usr/bin/python3)."""
import argparse
import math
import sys
import time

try:
    import numpy as np
except ImportError:  # pragma: no cover
    sys.exit("bench_numpy.py: numpy is not available for " + sys.executable +
             " (try /usr/bin/python3 with python3-numpy)")

LENGTH, GAMMA, RHO_MAX, CFL = 3000.0, 30.0, 0.4, 0.9


def initial_density(envs, cells, seed=1):
    rng = np.random.default_rng(seed)
    blocks = (cells + 31) // 32
    levels = 0.05 + 0.3 * rng.random((envs, blocks))
    return np.repeat(levels, 32, axis=1)[:, :cells].copy()


def run(rho, seconds):
    """Steps rho (envs x cells, in place) to `seconds`. All temporaries are preallocated
    and every ufunc writes with out=, so numpy allocates nothing per step (fresh large
    temporaries cost page faults on every operation, which would understate numpy)."""
    envs, cells = rho.shape
    dx = LENGTH / cells
    dt = CFL * dx / GAMMA
    rc = 0.5 * RHO_MAX
    steps = int(math.ceil(seconds / dt - 1e-12))
    flux = np.empty((envs, cells + 1))
    a = np.empty_like(rho)
    b = np.empty_like(rho)
    tmp = np.empty_like(rho)
    diff = np.empty_like(rho)
    t = 0.0
    for _ in range(steps):
        h = min(dt, seconds - t)
        # D = gamma a (1 - a / rho_max) with a = min(rho, rho_c); S likewise with max.
        np.minimum(rho, rc, out=a)
        np.multiply(a, -GAMMA / RHO_MAX, out=tmp)
        tmp += GAMMA
        a *= tmp
        np.maximum(rho, rc, out=b)
        np.multiply(b, -GAMMA / RHO_MAX, out=tmp)
        tmp += GAMMA
        b *= tmp
        np.minimum(a[:, :-1], b[:, 1:], out=flux[:, 1:-1])
        np.minimum(a[:, 0], b[:, 0], out=flux[:, 0])      # free: ghost = first cell
        np.minimum(a[:, -1], b[:, -1], out=flux[:, -1])   # free: ghost = last cell
        np.subtract(flux[:, :-1], flux[:, 1:], out=diff)
        diff *= h / dx
        rho += diff
        t += h
    return steps


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--cells", type=int, default=512)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--min-wall-s", type=float, default=1.0)
    args = p.parse_args()
    init = initial_density(args.envs, args.cells)
    updates, wall = 0, 0.0
    while wall < args.min_wall_s or updates == 0:
        rho = init.copy()
        t0 = time.perf_counter()
        steps = run(rho, args.seconds)
        wall += time.perf_counter() - t0
        updates += steps * args.envs * args.cells
    print(f"cell_updates_per_s={updates / wall:.6g}")
    print(f"final_mass_veh={rho.sum() * LENGTH / args.cells:.6g} repetitions_wall_s={wall:.3f}",
          file=sys.stderr)


if __name__ == "__main__":
    main()
