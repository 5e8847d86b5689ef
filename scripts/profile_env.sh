#!/usr/bin/env bash
# Where an env step's CPU time goes (docs/performance.md, "Where the time goes"): runs
# `vsl bench env` at 1 thread under `perf record` for each binary given, and prints per
# part the microseconds of CPU per env step: the part's samples / the sampling rate / the
# env steps run. CPU samples, not wall time, so that other load on a shared machine drops
# out; the bench's bare-solver rounds are left out, and so is libtbb (its workers spin
# around those rounds; at 1 thread the env's own TBB share is small). Each symbol counts in the first part
# whose pattern it contains. Compare binaries in one run (interleaved rounds).
# Usage: scripts/profile_env.sh [--rounds N] [--seconds S] [--config C] BIN...
#   e.g. scripts/profile_env.sh --rounds 2 /tmp/vsl-before build/vsl
set -euo pipefail
rounds=1 seconds=8 config=configs/default.toml
while [ $# -gt 0 ]; do
  case "$1" in
    --rounds) rounds="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    *) break ;;
  esac
done
if [ $# -lt 1 ]; then
  echo "usage: scripts/profile_env.sh [--rounds N] [--seconds S] [--config C] BIN..." >&2
  exit 2
fi
command -v perf >/dev/null || { echo "profile_env: perf is not installed" >&2; exit 2; }
for b in "$@"; do [ -x "$b" ] || { echo "profile_env: $b: not executable" >&2; exit 2; }; done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
freq=1999
for r in $(seq 1 "$rounds"); do
  for b in "$@"; do
    rate=$(perf record -q -o "$tmp/p.data" -F $freq "$b" bench env --config "$config" --envs 64 \
      --seconds "$seconds" --threads 1 2>/dev/null | sed -n 's/^env_steps_per_s=//p')
    perf report -i "$tmp/p.data" --no-children --sort dso,sym --stdio -F sample,dso,sym \
      2>/dev/null | grep -E '^ +[0-9]' > "$tmp/syms.txt"
    echo "# round $r, $b: $(uptime)"
    /usr/bin/python3 - "$rate" "$seconds" "$freq" "$tmp/syms.txt" <<'PY'
import sys
rate, seconds, freq, path = float(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
steps = rate * seconds
# (part, pattern): the first pattern a symbol contains names its part.
parts = [("fusion group sort", "sort<"), ("fusion group sort", "introsort"),
         ("AV pass: gather, selection", "MovingBottlenecksKernel"),
         ("AV pass: gather, selection", "AvPass"), ("AV pass: gather, selection", "SortRows"),
         ("AV pass: gather, selection", "GatherColumns"),
         ("AV pass: vector reconstruction", "ReconstructColumns"),
         ("AV rows: load, ODE, store", "AvRows"), ("AV rows: load, ODE, store", "MoveRows"),
         ("Godunov step", "StepKernel"), ("Godunov step", "StepRows"),
         ("Godunov step", "AdvanceToKernel"), ("stable step", "StableDtKernel"),
         ("FuseLanes", "FuseLanes"), ("RecordPings", "RecordPings"),
         ("env Observe", "TrafficVecEnv::Observe"), ("ping moves (memmove)", "memmove"),
         ("DesignTargetSpeed", "DesignTargetSpeed"), ("DesignTargetSpeed", "CapDeceleration"), ("malloc/free", "malloc"),
         ("malloc/free", "free"), ("strings", "basic_string")]
env_dsos = ("libc.so", "libstdc++", "libm.so")
got, total = {}, 0
for line in open(path):
    f = line.split()
    n, dso, sym = int(f[0]), f[1], " ".join(f[3:])
    # The bench's bare-solver rounds: the kernel and the round's own loop (a lambda of
    # BenchEnv, inlined into its TBB task).
    if "BareGodunovStep" in sym or ("BenchEnv(" in sym and "lambda" in sym):
        continue
    if not (dso == "vsl" or dso.startswith("vsl") or dso.startswith(env_dsos)):
        continue  # start-up: the loader, LibTorch's registrations, the kernel
    total += n
    for name, pat in parts:
        if pat in sym:
            got[name] = got.get(name, 0) + n
            break
us = lambda n: n / freq / steps * 1e6
print(f"env_steps_per_s={rate:.6g} env_cpu_us_per_step={us(total):.1f}")
for name in dict.fromkeys(p for p, _ in parts):
    print(f"  {name}: {us(got.get(name, 0)):.1f} us")
print(f"  everything else: {us(total - sum(got.values())):.1f} us")
PY
  done
done
