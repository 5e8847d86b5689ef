#!/usr/bin/env bash
# Rebuilds the shipped TSE predictor (paper, "Prediction Module") from scratch:
#   scripts/train_tse.sh [--set tse.key=value ...]      (overrides go to `vsl tse train`)
# 1. simulated mornings on configs/default.toml's road (configs/tse.toml: half PDE mornings
#    with incidents and slowdowns, half the environment's own mornings under the shipped
#    policy): 240 training days (seed 1) and 40 held-out test days (seed 100000), also split
#    by kind (test_pde.h5, test_env.h5);
# 2. trains the frontier Transformer (validation: the last 20% of the training days);
# 3. exports checkpoints/tse/predictor.pt (TorchScript, contract attributes) and scores it
#    on the held-out days against persistence and constant velocity
#    (checkpoints/tse/evaluation.txt), copying the run's config and learning curves.
# Minutes on 2 cores (dataset: seconds; training: ~20 s per epoch on an idle machine).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x build/vsl ] || scripts/setup.sh build vsl
WORK="${VSL_TSE_WORK:-checkpoints/runs/tse-$(date +%Y%m%d-%H%M%S)}"
OUT="${VSL_TSE_OUT:-checkpoints/tse}"
CONFIG="configs/tse.toml"
mkdir -p "$WORK" "$OUT"
start=$(date +%s)
build/vsl tse dataset --config "$CONFIG" --days 240 --seed 1 --out "$WORK/train.h5"
build/vsl tse dataset --config "$CONFIG" --days 40 --seed 100000 --out "$WORK/test.h5"
# The same held-out days split by kind: PDE mornings only, controlled environment days only.
build/vsl tse dataset --config "$CONFIG" --set tse.data.env_days_fraction=0 --days 40 \
  --seed 100000 --out "$WORK/test_pde.h5"
build/vsl tse dataset --config "$CONFIG" --set tse.data.env_days_fraction=1 --days 40 \
  --seed 100000 --out "$WORK/test_env.h5"
data=$(date +%s)
build/vsl tse train --config "$CONFIG" --data "$WORK/train.h5" \
  --set tse.output.run_dir="\"$WORK/run\"" "$@"
trained=$(date +%s)
build/vsl tse export --checkpoint "$WORK/run" --out "$OUT/predictor.pt"
{
  for t in test test_pde test_env; do
    build/vsl tse eval --data "$WORK/$t.h5" --predictor "$OUT/predictor.pt"
  done
} | tee "$OUT/evaluation.txt"
cp "$WORK/run/config.toml" "$WORK/run/metrics.csv" "$WORK/run/eval.csv" "$OUT/"
end=$(date +%s)
echo "# train_tse: dataset $((data - start)) s, training $((trained - data)) s, export + eval $((end - trained)) s" \
  | tee -a "$OUT/evaluation.txt"
echo "# run directory: $WORK (train.h5, test.h5, run/); predictor: $OUT/predictor.pt"
