#!/usr/bin/env bash
# The trained result of distributed training (docs/distributed.md): trains the
# default corridor on 1 rank and on 2 ranks for the same total steps, for several training
# seeds, evaluates each run on the held-out episodes (seeds 1000-1007) against the best
# constant, and prints one line per run and the mean and spread per layout.
#
# Layouts: "1x16" one process of 16 envs (configs/default.toml as it is), "2x8" 2 ranks of
# 8 envs (the same 16 envs and batch: the same run up to float summation order), "2x16" 2 ranks
# of 16 envs (the default config on each rank: twice the batch, half the updates).
#
# Usage: scripts/dist_train_eval.sh [--seeds "1 2"] [--layouts "1x16 2x8"] [--out DIR]
#                                   [--config FILE] [--vsl BINARY]
# Runs under nice; an existing complete run directory is evaluated again, not retrained.
set -euo pipefail
cd "$(dirname "$0")/.."
SEEDS="1 2"
LAYOUTS="1x16 2x8"
OUT=/tmp/vsl_dist_train
CONFIG=configs/default.toml
VSL=build/vsl
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) SEEDS="$2"; shift 2 ;;
    --layouts) LAYOUTS="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    --config) CONFIG="$2"; shift 2 ;;
    --vsl) VSL="$2"; shift 2 ;;
    *) echo "dist_train_eval: unknown option $1" >&2; exit 2 ;;
  esac
done
mkdir -p "$OUT"
echo "# $(date -u +%FT%TZ) $(uname -n), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# layout seed updates steps train_wall_s throughput_vs_none_pct pct_of_best_constant"
for seed in $SEEDS; do
  for layout in $LAYOUTS; do
    ranks=${layout%x*}
    envs=${layout#*x}
    run="$OUT/${layout}_seed$seed"
    log="$OUT/${layout}_seed$seed.train.log"
    if ! grep -q "training complete" "$log" 2>/dev/null; then
      rm -rf "$run"
      start=$(date +%s.%N)
      nice "$VSL" train --config "$CONFIG" --quiet --nproc "$ranks" \
        --set "output.run_dir=\"$run\"" --set "train.seed=$seed" --set "train.num_envs=$envs" \
        > "$log" 2>&1
      end=$(date +%s.%N)
      echo "wall_s $(echo "$end - $start" | bc)" >> "$log"
    fi
    nice "$VSL" evaluate --checkpoint "$run" --config "$CONFIG" --baseline none --baseline sweep \
      --episodes 8 --seed 1000 --out "$OUT/${layout}_seed$seed.h5" > "$OUT/${layout}_seed$seed.eval.log" 2>&1
    summary=$(grep "^# policy:" "$OUT/${layout}_seed$seed.eval.log")
    vs_none=$(echo "$summary" | sed -E 's/.*throughput ([-+0-9.]+)% vs none.*/\1/')
    of_best=$(echo "$summary" | sed -E 's/.* ([0-9.]+)% of the best constant.*/\1/')
    last=$(tail -n 1 "$run/metrics.csv")
    echo "$layout $seed $(echo "$last" | cut -d, -f1) $(echo "$last" | cut -d, -f2)" \
         "$(grep '^wall_s' "$log" | cut -d' ' -f2) $vs_none $of_best"
  done
done | tee "$OUT/results.txt"
echo "# per layout: mean and spread (max - min) of pct_of_best_constant over the seeds"
awk '!/^#/ { n[$1]++; s[$1] += $7; if (!($1 in lo) || $7 < lo[$1]) lo[$1] = $7;
             if (!($1 in hi) || $7 > hi[$1]) hi[$1] = $7 }
     END { for (k in n) printf "%s mean %.2f%% spread %.2f (%d seeds)\n", k, s[k] / n[k], hi[k] - lo[k], n[k] }' \
  "$OUT/results.txt"
