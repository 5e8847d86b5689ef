#!/usr/bin/python3
"""Soak test of the planner service (`vsl plan --watch DIR`), issue 12.

Feeds the service UPDATES good TSE snapshots on loopback files (the watched directory),
interleaved with 10% bad inputs, one of four kinds in turn:
  malformed     garbage that is not the CSV layout;
  truncated     a good snapshot cut in the middle of a row;
  stale         a snapshot not later than the last update;
  half-written  a partial file under a temporary name (*.csv.tmp, never renamed), which
                the service must ignore.
Files are written under a temporary name and renamed into DIR (the producer contract), in
batches, and the script waits for every batch's outcomes in the service log.
While it runs, a reader thread keeps parsing speed_planner.json: it must never see a partial
plan. After every bad input the plan on disk must be byte-identical to the previous good
one. Memory must stay flat: VmRSS at the end within 10% of VmRSS after warm-up.
Every update must be logged with its outcome.

Usage: scripts/soak_planner.py [UPDATES] [--vsl build/vsl] [--timeout-s S]
Prints key=value figures; exit 0 when every check holds, 1 otherwise.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T0 = 1700000000.0


def snapshot(t, queue):
    """Segment speeds every 500 m on 15 km; a queue (6 m/s) on [8000, 9000] when queue."""
    rows = ["time_s,position_m,speed_mps"]
    x = 250.0
    while x < 15000.0:
        v = 6.0 if queue and 8000.0 <= x <= 9000.0 else 28.0
        rows.append("%.1f,%.1f,%.1f" % (t, x, v))
        x += 500.0
    return "\n".join(rows) + "\n"


def rss_kb(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("updates", nargs="?", type=int, default=10000)
    ap.add_argument("--vsl", default=os.path.join(ROOT, "build", "vsl"))
    ap.add_argument("--timeout-s", type=float, default=1800.0)
    ap.add_argument("--batch", type=int, default=10)
    args = ap.parse_args()

    work = tempfile.mkdtemp(prefix="vsl_soak_")
    watch = os.path.join(work, "watch")
    stage = os.path.join(work, "stage")
    os.makedirs(watch)
    os.makedirs(stage)
    out = os.path.join(work, "speed_planner.json")
    policy = os.path.join(work, "policy.pt")
    log_path = os.path.join(work, "service.log")
    subprocess.run([args.vsl, "plan", "--write-demo-policy", policy], check=True,
                   stdout=subprocess.DEVNULL)
    log = open(log_path, "w")
    svc = subprocess.Popen(
        [args.vsl, "plan", "--watch", watch, "--policy", policy, "--config",
         os.path.join(ROOT, "configs", "planner.toml"), "--out", out, "--poll-s", "0.001",
         "--set", "planner.max_snapshot_age_s=0"],
        stdout=log, stderr=log)

    stop = threading.Event()
    reads = {"ok": 0, "partial": 0, "missing": 0}

    def reader():
        while not stop.is_set():
            try:
                with open(out, "rb") as f:
                    data = f.read()
            except FileNotFoundError:
                reads["missing"] += 1
                continue
            try:
                recs = json.loads(data)
                assert isinstance(recs, list) and len(recs) > 0
                reads["ok"] += 1
            except Exception:
                reads["partial"] += 1

    def log_lines():
        with open(log_path) as f:
            return [l for l in f.read().splitlines() if ": planned " in l or " skipped " in l
                    or " failed on " in l]

    failures = []
    rt = threading.Thread(target=reader, daemon=True)
    rt.start()
    start = time.time()
    seq = 0          # file sequence number (names sort in order)
    t = T0
    good = bad = 0
    bad_kinds = ["malformed", "truncated", "stale", "half-written"]
    expected_lines = 0
    rss_warm = rss_end = None
    expected_skips = 0
    def wait_for(n_lines):
        deadline = time.time() + 60.0
        while True:
            if len(log_lines()) >= n_lines:
                return
            if svc.poll() is not None:
                failures.append("service exited with %d" % svc.returncode)
                raise RuntimeError("service died")
            if time.time() > deadline or time.time() - start > args.timeout_s:
                failures.append("timeout waiting for outcomes (%d of %d)" %
                                (len(log_lines()), n_lines))
                raise RuntimeError("timeout")
            time.sleep(0.002)

    def publish(name, text, tmp_name=False):
        staged = os.path.join(stage, name)
        with open(staged, "w") as f:
            f.write(text)
        os.replace(staged, os.path.join(watch, name + (".tmp" if tmp_name else "")))

    try:
        while good < args.updates:
            # Good snapshots in batches; every 10th file is a bad one, published alone so
            # that the plan on disk can be compared before and after it.
            n_batch = 0
            while good < args.updates and n_batch < args.batch:
                seq += 1
                if seq % 10 == 0:
                    break
                t += 60.0
                publish("%08d.csv" % seq, snapshot(t, (seq // 50) % 2 == 0))
                good += 1
                n_batch += 1
                expected_lines += 1
            wait_for(expected_lines)
            if rss_warm is None and good >= min(500, args.updates // 4):
                rss_warm = rss_kb(svc.pid)
            if seq % 10 != 0 or good >= args.updates:
                continue
            with open(out, "rb") as f:
                before = f.read()
            kind = bad_kinds[(seq // 10) % 4]
            bad += 1
            if kind == "malformed":
                publish("%08d.csv" % seq, "this is not,a tse file\n\x00\x01garbage\n")
            elif kind == "truncated":
                full = snapshot(t + 60.0, True)
                publish("%08d.csv" % seq, full[: len(full) // 2 + 3])
            elif kind == "stale":
                publish("%08d.csv" % seq, snapshot(t - 60.0, True))
            else:
                # A producer that broke the contract: a partial file under a temporary
                # name, never renamed; the service must not read it.
                publish("%08d.csv" % seq, snapshot(t + 60.0, True)[:200], tmp_name=True)
            if kind != "half-written":
                expected_lines += 1
                expected_skips += 1
                wait_for(expected_lines)
            with open(out, "rb") as f:
                after = f.read()
            if after != before:
                failures.append("plan changed after a %s input (file %d)" % (kind, seq))
        rss_end = rss_kb(svc.pid)
    except RuntimeError:
        pass
    finally:
        stop.set()
        rt.join(timeout=5)
        svc.terminate()
        try:
            svc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            svc.kill()
        log.close()
    wall = time.time() - start
    lines = log_lines()
    planned = sum(1 for l in lines if ": planned " in l)
    skipped = sum(1 for l in lines if " skipped " in l or " failed on " in l)
    with open(log_path) as f:
        tmp_mentions = sum(1 for l in f if ".csv.tmp" in l)
    if planned != good:
        failures.append("planned %d of %d good updates (plans lost: %d)" % (planned, good,
                                                                           good - planned))
    if skipped != expected_skips:
        failures.append("logged %d bad inputs, expected %d" % (skipped, expected_skips))
    if tmp_mentions:
        failures.append("the service read %d half-written *.tmp files" % tmp_mentions)
    if reads["partial"]:
        failures.append("a reader saw %d partial plans" % reads["partial"])
    if rss_warm and rss_end and rss_end > 1.10 * rss_warm:
        failures.append("RSS grew from %d kB to %d kB" % (rss_warm, rss_end))
    print("soak_updates=%d" % good)
    print("soak_bad_inputs=%d" % bad)
    print("soak_planned=%d" % planned)
    print("soak_plans_lost=%d" % (good - planned))
    print("soak_bad_logged=%d" % skipped)
    print("soak_reader_reads=%d soak_reader_partial=%d" % (reads["ok"], reads["partial"]))
    print("soak_rss_warm_kb=%s soak_rss_end_kb=%s" % (rss_warm, rss_end))
    print("soak_wall_s=%.1f" % wall)
    for f in failures:
        print("soak_failure=%s" % f)
    print("soak_ok=%d" % (0 if failures else 1))
    if not failures:
        shutil.rmtree(work, ignore_errors=True)
    else:
        print("soak_work_dir=%s" % work)
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
