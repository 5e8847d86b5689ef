#!/usr/bin/env bash
# Re-ships the shipped policies under checkpoints/ from the current build, one command for all
# (what a change of the numerics' bits requires: the BLAS, the learner, the env's arithmetic).
#   scripts/ship_checkpoints.sh [NAME...]      (default: default onelane paper microsim microsim_4lane)
# NAME is a directory of checkpoints/. Each is trained from its own training config
# (default: configs/default.toml, onelane: configs/onelane.toml, a twin world:
# checkpoints/NAME/config.toml, the twin with the training's overrides and its [calibration]
# table), exported, and evaluated on the held-out episodes 1000-1007 against `none` and the
# constant sweep. Then policy.pt, config.toml, metrics.csv, eval.csv and evaluation.txt
# replace the shipped files (each by a rename, so an interrupted run leaves the old file).
# The TSE predictor (checkpoints/tse) has its own script, scripts/train_tse.sh.
# Scratch runs go to $VSL_SHIP_WORK (default checkpoints/runs/ship-<date>).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x build/vsl ] || scripts/setup.sh build vsl
NAMES=("$@")
[ "${#NAMES[@]}" -gt 0 ] || NAMES=(default onelane paper microsim microsim_4lane)
WORK="${VSL_SHIP_WORK:-checkpoints/runs/ship-$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$WORK"

config_of() {
  case "$1" in
    default) echo configs/default.toml ;;
    onelane) echo configs/onelane.toml ;;
    *) [ -f "checkpoints/$1/twin.toml" ] || { echo "ship: checkpoints/$1 is not a twin world" >&2; exit 2; }
       echo "checkpoints/$1/config.toml" ;;
  esac
}

# Replaces checkpoints/NAME/FILE by a copy of SRC, atomically.
install_file() {
  local src="$1" dst="$2"
  cp "$src" "$dst.tmp.$$" && mv "$dst.tmp.$$" "$dst"
}

for name in "${NAMES[@]}"; do
  [ -d "checkpoints/$name" ] || { echo "ship: no checkpoints/$name" >&2; exit 2; }
  config="$(config_of "$name")"
  run="$WORK/$name"
  # The twins' training config is itself the input: copy it first, the run rewrites it.
  cp "$config" "$WORK/$name.input.toml"
  start=$(date +%s)
  build/vsl train --config "$WORK/$name.input.toml" --set output.run_dir="\"$run\""
  trained=$(date +%s)
  build/vsl export --checkpoint "$run" --out "$run/policy.pt"
  build/vsl evaluate --config "$WORK/$name.input.toml" --policy "$run/policy.pt" --run-dir "$run" \
    --baseline none --baseline sweep --episodes 8 --seed 1000 --figures "$run/figures" \
    --out "$run/evaluation.h5" --summary-csv "$run/evaluation_summary.csv" > "$run/evaluation.txt"
  echo "# trained with: vsl train --config $config (scripts/ship_checkpoints.sh, commit $(git rev-parse --short HEAD), $((trained - start)) s of training on $(nproc) cores)" >> "$run/evaluation.txt"
  for f in policy.pt config.toml metrics.csv eval.csv evaluation.txt; do
    install_file "$run/$f" "checkpoints/$name/$f"
  done
  if [ -f "checkpoints/$name/learning_curve.png" ]; then
    install_file "$run/figures/evaluation_learning_curve.png" "checkpoints/$name/learning_curve.png"
  fi
  echo "ship: checkpoints/$name re-shipped ($((trained - start)) s of training)"
  tail -3 "checkpoints/$name/evaluation.txt"
done
