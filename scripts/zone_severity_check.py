#!/usr/bin/env python3
"""How well does a statistic of the AVs' pings in the zone separate the day's severity?

Reads `vsl evaluate --out RUN.h5` (groups /<controller>/episode_<k>/ with the recorded
`severity` attribute, av/position and av/speed [T, AVs] and density [T, cells] once a
minute) and prints, for each controller and at minutes 10, 20 and 30, the correlation
across episodes between the recorded severity and:
  - v_zone: the mean speed of the AV samples inside the zone [x_bn, x_bn + length];
  - s_hat (gap): the least-squares severity of src/control/zone_estimate.h on those samples
    with the density the AV's gap reports (its cell's density, times 1 + noise N(0, 1));
  - s_hat (zone mean): the same with the zone's mean density (an oracle: no AV reads it);
  - s_hat (env): with planner.zone_inputs, the estimator's own value at that minute (the
    zone_severity dataset: every substep's pings, the env's gap noise).
s_hat accumulates every sample from minute 0 up to the minute, as the estimator's running
sums do. The zone law is configs/default.toml's (limit 30, onset 0.03, full 0.16, congested
18 m/s at severity 1, rho_max 0.32): y = limit - v / (1 - k / rho_max), z = limit - g(k),
s_hat = sum z y / sum z^2 (issue 27, item 5, session 11; docs/results.md).

    scripts/zone_severity_check.py [--noise 0.3] [--seed 1] RUN.h5

Standard library and h5dump (Debian: hdf5-tools) only.
"""
import argparse
import math
import random
import subprocess
import sys
import tempfile

LIMIT, ONSET, FULL, CONG, RHO_MAX = 30.0, 0.03, 0.16, 18.0, 0.32
X0, X1 = 8600.0, 9200.0


def dataset(path, name):
    with tempfile.NamedTemporaryFile("r", suffix=".txt") as tmp:
        r = subprocess.run(["h5dump", "-y", "-w", "0", "-d", name, "-o", tmp.name, path],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if r.returncode != 0:
            sys.exit("zone_severity_check.py: %s: no dataset %s" % (path, name))
        return [float(v) for v in tmp.read().replace("\n", " ").split(",") if v.strip()]


def attribute(path, group, name):
    r = subprocess.run(["h5dump", "-a", group + "/" + name, path], capture_output=True, text=True)
    for line in r.stdout.splitlines():
        line = line.strip()
        if line.startswith("(0):"):
            return float(line.split(":")[1])
    sys.exit("zone_severity_check.py: %s: no attribute %s/%s" % (path, group, name))


def g(k):
    if k <= ONSET:
        return LIMIT
    if k >= FULL:
        return CONG
    return LIMIT + (k - ONSET) / (FULL - ONSET) * (CONG - LIMIT)


def has_dataset(path, name):
    r = subprocess.run(["h5ls", path + name], capture_output=True, text=True)
    return r.returncode == 0


def corr(a, b):
    n = len(a)
    ma, mb = sum(a) / n, sum(b) / n
    sa = math.sqrt(sum((x - ma) ** 2 for x in a))
    sb = math.sqrt(sum((y - mb) ** 2 for y in b))
    return sum((x - ma) * (y - mb) for x, y in zip(a, b)) / (sa * sb) if sa > 0 and sb > 0 else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--noise", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--minutes", default="10,20,30,45")
    a = ap.parse_args()
    minutes = [int(m) for m in a.minutes.split(",")]
    rng = random.Random(a.seed)
    out = subprocess.run(["h5ls", a.file], capture_output=True, text=True).stdout.splitlines()
    controllers = [l.split()[0] for l in out if l.split()[1:2] == ["Group"]]
    for ctl in controllers:
        eps = sorted(int(l.split()[0][8:]) for l in subprocess.run(
            ["h5ls", "%s/%s" % (a.file, ctl)], capture_output=True, text=True).stdout.splitlines()
            if l.startswith("episode_"))
        rows = {m: [] for m in minutes}
        for k in eps:
            grp = "/%s/episode_%d" % (ctl, k)
            sev = attribute(a.file, grp, "severity")
            x = dataset(a.file, grp + "/x")
            rho = dataset(a.file, grp + "/density")
            pos = dataset(a.file, grp + "/av/position")
            spd = dataset(a.file, grp + "/av/speed")
            env_s = (dataset(a.file, grp + "/zone_severity")
                     if has_dataset(a.file, grp + "/zone_severity") else None)
            nc, na = len(x), len(pos) // (len(rho) // len(x))
            zone = [c for c, xc in enumerate(x) if X0 <= xc <= X1]
            dx = x[1] - x[0]
            sums = [0.0, 0.0, 0.0, 0.0, 0.0, 0]  # zy, zz (gap), zy, zz (mean), v, n
            for t in range(max(minutes) + 1):
                kbar = sum(rho[t * nc + c] for c in zone) / len(zone)
                for i in range(na):
                    p, v = pos[t * na + i], spd[t * na + i]
                    if not (X0 <= p <= X1) or math.isnan(p) or math.isnan(v):
                        continue
                    c = min(nc - 1, int(p / dx))
                    kg = rho[t * nc + c] * (1.0 + a.noise * rng.gauss(0.0, 1.0))
                    for j, kk in ((0, kg), (2, kbar)):
                        y = LIMIT - v / max(1e-9, 1.0 - kk / RHO_MAX)
                        z = LIMIT - g(kk)
                        sums[j] += z * y
                        sums[j + 1] += z * z
                    sums[4] += v
                    sums[5] += 1
                if t in rows:
                    n = sums[5]
                    rows[t].append((sev, sums[4] / n if n else float("nan"),
                                    sums[0] / sums[1] if sums[1] > 0 else float("nan"),
                                    sums[2] / sums[3] if sums[3] > 0 else float("nan"), n,
                                    env_s[t] if env_s else float("nan")))
        print("controller=%s episodes=%d" % (ctl, len(eps)))
        for m in minutes:
            r = [q for q in rows[m] if not any(math.isnan(v) for v in q[:5])]
            sev = [q[0] for q in r]
            err = lambda j: math.sqrt(sum((q[j] - q[0]) ** 2 for q in r) / len(r))
            print("  minute=%d samples_mean=%.1f corr(v_zone)=%.3f corr(s_hat_gap)=%.3f rmse=%.3f "
                  "corr(s_hat_zone_mean)=%.3f rmse=%.3f" % (
                      m, sum(q[4] for q in r) / len(r), corr(sev, [q[1] for q in r]),
                      corr(sev, [q[2] for q in r]), err(2), corr(sev, [q[3] for q in r]), err(3))
                  + ("" if math.isnan(r[0][5]) else " corr(s_hat_env)=%.3f rmse=%.3f sd_sev=%.3f" % (
                      corr(sev, [q[5] for q in r]), err(5),
                      math.sqrt(sum((q[0] - sum(sev) / len(sev)) ** 2 for q in r) / len(r)))))


if __name__ == "__main__":
    main()
