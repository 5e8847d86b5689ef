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

--detail adds, per episode and pooled over the classes, what the policy did before its
onset (session 10, continued): its mean rho_b over the --window-min minutes before it, the
share of those minutes at or above --floor-rho (where u_b = V(rho_b) falls to the meter's
floor w_release and every rho_b releases the same q_t = (1 - release_margin) q_cap: the
default's 0.2718 is V^-1(4.52 m/s), q_meter(4.52) = 0.95 x 1.69 veh/s in `vsl analyze`'s
meter table), and its reaction: the minutes from the zone's first mean density above
--warn (0.12) to the policy's first rho_b below --react-rho (0.22).

--severe S adds the policy's mean % of the baseline on the days whose recorded severity
(the episode group's `severity` attribute) is above S and on the others, per file and
pooled (session 11: S = 1.05 splits the 16 development days into edge4's 8 severe ones
and 8 mild ones).

    scripts/breakdown_onset.py [--baseline constant_0.26] [--zone-m 8600 9200]
        [--threshold 0.14] [--slack-min 2] [--detail [--window-min 5] [--floor-rho 0.2718]
        [--warn 0.12] [--react-rho 0.22]] [--severe 1.05] RUN.h5 [RUN.h5 ...]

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


def zone_density(path, group, cells):
    """The zone's mean density per recorded minute."""
    d = dataset(path, group + "/density")
    n = len(dataset(path, group + "/x"))
    return [sum(d[t * n + c] for c in cells) / len(cells) for t in range(len(d) // n)]


def attribute(path, group, name):
    """A scalar attribute of a group (h5dump's text)."""
    r = subprocess.run(["h5dump", "-a", group + "/" + name, path], capture_output=True, text=True)
    for line in r.stdout.splitlines():
        line = line.strip()
        if line.startswith("(0):"):
            return float(line.split(":", 1)[1])
    sys.exit("breakdown_onset.py: %s: no attribute %s/%s" % (path, group, name))


def first_above(series, threshold):
    return next((t for t, v in enumerate(series) if v > threshold), len(series))


def onset_min(path, group, cells, threshold):
    return first_above(zone_density(path, group, cells), threshold)


def detail(path, group, cells, onset, a):
    """(mean rho_b, share at the floor) over the window before onset, and the reaction lag."""
    rho_b = dataset(path, group + "/rho_b")
    w = rho_b[max(0, onset - a.window_min):onset] or rho_b[:1]
    warn = first_above(zone_density(path, group, cells), a.warn)
    lag = next((t - warn for t in range(warn, len(rho_b)) if rho_b[t] < a.react_rho), None)
    return sum(w) / len(w), sum(1 for v in w if v >= a.floor_rho) / len(w), lag


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--baseline", default="constant_0.26")
    ap.add_argument("--zone-m", nargs=2, type=float, default=[8600.0, 9200.0])
    ap.add_argument("--threshold", type=float, default=0.14)
    ap.add_argument("--slack-min", type=int, default=2)
    ap.add_argument("--detail", action="store_true")
    ap.add_argument("--window-min", type=int, default=5)
    ap.add_argument("--floor-rho", type=float, default=0.2718)
    ap.add_argument("--warn", type=float, default=0.12)
    ap.add_argument("--react-rho", type=float, default=0.22)
    ap.add_argument("--severe", type=float, default=None)
    a = ap.parse_args()
    pooled = {"later": [], "within": [], "earlier": []}
    by_day = {"severe": [], "mild": []}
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
            op = onset_min(path, p, cells, a.threshold)
            rows.append((op, onset_min(path, b, cells, a.threshold), pct) +
                        (detail(path, p, cells, op, a) if a.detail else ()))
            if a.severe is not None:
                day = "severe" if attribute(path, p, "severity") > a.severe else "mild"
                by_day[day].append(pct)
            if a.detail:
                r = rows[-1]
                print("%s episode %d: onset policy %d, %s %d, %.2f%%; before it rho_b %.3f, "
                      "at the floor %.0f%%, reaction %s min" % (
                          path, k, r[0], a.baseline, r[1], pct, r[3], 100 * r[4],
                          "-" if r[5] is None else r[5]))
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
    if a.severe is not None:
        print("by severity (pooled): %s" % ", ".join(
            "%s %d (%.2f%%)" % (k, len(v), sum(v) / len(v)) if v else "%s 0" % k
            for k, v in (("severe > %g" % a.severe, by_day["severe"]),
                         ("mild", by_day["mild"]))))


def summary(cls):
    parts = []
    for key, rows in cls.items():
        mean = " (%.2f%%)" % (sum(r[2] for r in rows) / len(rows)) if rows else ""
        if rows and len(rows[0]) > 3:
            lags = [r[5] for r in rows if r[5] is not None]
            mean += " [rho_b %.3f, at the floor %.0f%%, reaction %s min]" % (
                sum(r[3] for r in rows) / len(rows), 100 * sum(r[4] for r in rows) / len(rows),
                "%.1f" % (sum(lags) / len(lags)) if lags else "-")
        parts.append("%s %d%s" % (key, len(rows), mean))
    return ", ".join(parts)


if __name__ == "__main__":
    main()
