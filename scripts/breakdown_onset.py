#!/usr/bin/env python3
"""When does the weaving zone break down, under the policy and under a constant?

Reads the per-episode fields that `vsl evaluate --out RUN.h5` writes (groups /<controller>/
episode_<k>/ with x, density [T, cells], throughput [T]) and prints, per file, the minute of
the zone's breakdown under `policy` and under the baseline controller (the first minute at
which the mean density of the cells whose centres lie in the zone exceeds the threshold; an
overloaded zone of configs/default.toml settles at rho_max/2 = 0.16 veh/m, a metered one
stays near 0.11-0.13), and the policy's episode throughput as % of the baseline's on the
episodes where the policy breaks down later (by more than --slack-min), within the slack,
or earlier (docs/results.md, issue 27 item 5, session 10).

    scripts/breakdown_onset.py [--baseline constant_0.26] [--zone-m 8600 9200]
        [--threshold 0.14] [--slack-min 2] RUN.h5 [RUN.h5 ...]

Standard library and h5dump (Debian: hdf5-tools) only.
"""
import argparse
import os
import subprocess
import sys
import tempfile


def dataset(path, name):
    """The dataset `name` of HDF5 file `path` as a flat list of floats (h5dump's raw output)."""
    with tempfile.NamedTemporaryFile("r", suffix=".txt") as tmp:
        r = subprocess.run(["h5dump", "-y", "-w", "0", "-d", name, "-o", tmp.name, path],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if r.returncode != 0:
            sys.exit("breakdown_onset.py: %s: no dataset %s (%s)" % (path, name, r.stderr.strip()))
        return [float(v) for v in tmp.read().replace("\n", " ").split(",") if v.strip()]


def episodes(path, controller):
    out = subprocess.run(["h5ls", "%s/%s" % (path, controller)], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit("breakdown_onset.py: %s has no group /%s" % (path, controller))
    return sorted(int(line.split()[0][len("episode_"):]) for line in out.stdout.splitlines()
                  if line.startswith("episode_"))


def onset_min(path, group, cells, threshold):
    d = dataset(path, group + "/density")
    n = len(dataset(path, group + "/x"))
    steps = len(d) // n
    for t in range(steps):
        if sum(d[t * n + c] for c in cells) / len(cells) > threshold:
            return t
    return steps


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--baseline", default="constant_0.26")
    ap.add_argument("--zone-m", nargs=2, type=float, default=[8600.0, 9200.0])
    ap.add_argument("--threshold", type=float, default=0.14)
    ap.add_argument("--slack-min", type=int, default=2)
    a = ap.parse_args()
    pooled = {"later": [], "within": [], "earlier": []}
    for path in a.files:
        if not os.path.isfile(path):
            sys.exit("breakdown_onset.py: %s: no such file" % path)
        ks = episodes(path, "policy")
        x = dataset(path, "/policy/episode_%d/x" % ks[0])
        cells = [i for i, xi in enumerate(x) if a.zone_m[0] <= xi <= a.zone_m[1]]
        rows = []
        for k in ks:
            p, b = "/policy/episode_%d" % k, "/%s/episode_%d" % (a.baseline, k)
            pct = 100.0 * sum(dataset(path, p + "/throughput")) / sum(dataset(path, b + "/throughput"))
            rows.append((onset_min(path, p, cells, a.threshold),
                         onset_min(path, b, cells, a.threshold), pct))
        cls = {"later": [r for r in rows if r[0] > r[1] + a.slack_min],
               "within": [r for r in rows if abs(r[0] - r[1]) <= a.slack_min],
               "earlier": [r for r in rows if r[0] < r[1] - a.slack_min]}
        for key in cls:
            pooled[key] += cls[key]
        n = len(rows)
        print("%s: onset policy %.1f min, %s %.1f min; %s" % (
            path, sum(r[0] for r in rows) / n, a.baseline, sum(r[1] for r in rows) / n,
            summary(cls)))
    if len(a.files) > 1:
        print("pooled: %s" % summary(pooled))


def summary(cls):
    parts = []
    for key, rows in cls.items():
        mean = " (%.2f%%)" % (sum(r[2] for r in rows) / len(rows)) if rows else ""
        parts.append("%s %d%s" % (key, len(rows), mean))
    return ", ".join(parts)


if __name__ == "__main__":
    main()
