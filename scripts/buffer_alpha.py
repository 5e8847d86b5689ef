#!/usr/bin/env python3
"""The alpha a buffer of AVs actually meters with, from `vsl microsim` HDF5 runs (issue 16).

For each run: the mean mainline flow q just upstream of the zone (the /edie cell holding
--x-up-m) over the window, and the time-weighted mean speed w of the AVs between --buffer-m
(their /av_frame records). The effective alpha is the one whose moving meter passes q at w
on the planner's Greenshields FD (src/design/controllability.h, step 1):
    q_meter(w) = rho_max / (4 gamma) (gamma - w) (alpha gamma + (1 - sqrt(1 - alpha))^2 w),
solved by bisection. `vsl calibrate` measures alpha next to sparse probe AVs; this is the
same law's alpha for the dense, planner-driven buffer.

Needs numpy and h5py (Debian: python3-numpy, python3-h5py; h5py is not in scripts/setup.sh).
Usage: scripts/buffer_alpha.py RUN.h5 [RUN.h5 ...] [--gamma-mps 30 --rho-max 0.32]
"""
import argparse
import sys

import h5py
import numpy as np


def meter_flow(w, alpha, gamma, rho_max):
    s = np.sqrt(1.0 - alpha)
    return rho_max / (4.0 * gamma) * (gamma - w) * (alpha * gamma + (1.0 - s) ** 2 * w)


def effective_alpha(q, w, gamma, rho_max):
    lo, hi = 1e-9, 1.0 - 1e-12
    if meter_flow(w, hi, gamma, rho_max) < q:
        return float("nan")  # more flow than any alpha < 1 passes at w
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if meter_flow(w, mid, gamma, rho_max) < q:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--gamma-mps", type=float, default=30.0, help="planner FD ([fd] gamma_mps)")
    p.add_argument("--rho-max", type=float, default=0.32, help="planner FD, all lanes")
    p.add_argument("--x-up-m", type=float, default=8850.0, help="flow cell before the zone")
    p.add_argument("--buffer-m", type=float, nargs=2, default=[7000.0, 8500.0])
    p.add_argument("--window-s", type=float, nargs=2, default=[1200.0, 5400.0])
    a = p.parse_args()
    alphas = []
    for fn in a.runs:
        try:
            f = h5py.File(fn, "r")
            e, d = f["edie"], f["av_frame"][:]
        except (OSError, KeyError) as err:
            print(f"buffer_alpha.py: error: {fn}: {err}", file=sys.stderr)
            sys.exit(2)
        x, t = e["x_m"][:], e["t_s"][:]
        q = e["flow_veh_per_s"][:].reshape(len(t), len(x))
        tw = (t > a.window_s[0]) & (t < a.window_s[1])
        q_up = float(np.nanmean(q[tw, np.argmin(np.abs(x - a.x_up_m))]))
        # One record per AV and time bin: its first frame cell ahead (each carries the AV's
        # speed and time in the bin).
        xi0 = np.min(d["xi_m"][d["xi_m"] > 0.0])
        sel = ((d["av_time_s"] >= 30.0) & (d["av_x_m"] > a.buffer_m[0]) &
               (d["av_x_m"] < a.buffer_m[1]) & (d["t_s"] > a.window_s[0]) &
               (d["t_s"] < a.window_s[1]) & (np.abs(d["xi_m"] - xi0) < 1e-6))
        if not sel.any():
            print(f"{fn}: no AV in the buffer region")
            continue
        w = float(np.average(d["av_speed_mps"][sel], weights=d["av_time_s"][sel]))
        al = effective_alpha(q_up, w, a.gamma_mps, a.rho_max)
        alphas.append(al)
        print(f"{fn}: q_up {q_up * 3600:.0f} veh/h, buffer AV speed {w:.2f} m/s, "
              f"effective alpha {al:.3f}")
    if alphas:
        print(f"mean effective alpha {np.nanmean(alphas):.3f} over {len(alphas)} runs")


if __name__ == "__main__":
    main()
