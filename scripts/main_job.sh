#!/usr/bin/env bash
# The main job (README): install what is needed, build the `vsl` binary, train the default
# policy on configs/default.toml, export it as TorchScript, and evaluate it against the
# baselines (no control, and a sweep of constant rho_b, also picked on the training seeds and
# scored held out), printing the table (and evaluation_summary.csv).
#   scripts/main_job.sh [--set dotted.key=value ...]   (overrides go to `vsl train`)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh build vsl
# A fresh run directory per run (the trainer never overwrites one; `vsl train --resume DIR`
# continues it). The shipped policy is checkpoints/default/policy.pt, made by this script.
RUN_DIR="${VSL_RUN_DIR:-checkpoints/runs/default-$(date +%Y%m%d-%H%M%S)}"
CONFIG="configs/default.toml"
start=$(date +%s)
build/vsl train --config "$CONFIG" --set output.run_dir="\"$RUN_DIR\"" "$@"
trained=$(date +%s)
build/vsl export --checkpoint "$RUN_DIR" --out "$RUN_DIR/policy.pt"
build/vsl evaluate --config "$CONFIG" --policy "$RUN_DIR/policy.pt" --run-dir "$RUN_DIR" \
  --baseline none --baseline sweep --episodes 8 --seed 1000 \
  --out "$RUN_DIR/evaluation.h5" --figures "$RUN_DIR/figures" \
  --summary-csv "$RUN_DIR/evaluation_summary.csv"
end=$(date +%s)
echo "# run directory: $RUN_DIR (policy.pt, evaluation.h5, figures/)"
echo "# main job: training $((trained - start)) s, export + evaluation $((end - trained)) s"
