#!/usr/bin/env bash
# Issue 27's learner ablation: train one configuration of configs/default.toml over several
# training seeds, evaluate each policy beside `none` and the constant sweep on the same
# episodes, and print per seed the % of the in-sample best constant, the gain against none
# and its share of `vsl analyze`'s gain bound, then the mean and the spread.
#
#   scripts/ablation_27.sh [-l LABEL] [-s EVAL_SEED] [-e EPISODES] [-t "1 2 3"] [-r ROOT] \
#       [-c CONFIG] [--set dotted.key=value ...]
#
# Defaults: development episodes (seed 2000, 16 episodes), training seeds 1 2 3, run
# directories ROOT/LABEL_sS (ROOT: runs/ablation_27), CONFIG configs/default.toml. Held-out reporting is
# `-s 1000 -e 8` with the same LABEL and --set list: a run directory whose policy.pt was
# trained with the same --set list is re-used, not re-trained, so a finalist is scored
# held out without a second training (select on development seeds only).
# Every --set goes to `vsl train`, `vsl evaluate` and `vsl analyze` alike. Long jobs run
# under `nice -n 10` (VSL_NICE to change). One line per run is appended to ROOT/ablation.tsv.
set -euo pipefail
cd "$(dirname "$0")/.."

label="default" eval_seed=2000 episodes=16 seeds="1 2 3" root="runs/ablation_27"
config="configs/default.toml"
sets=()
while (($#)); do
  case "$1" in
    -l) label="$2"; shift 2 ;;
    -s) eval_seed="$2"; shift 2 ;;
    -e) episodes="$2"; shift 2 ;;
    -t) seeds="$2"; shift 2 ;;
    -r) root="$2"; shift 2 ;;
    -c) config="$2"; shift 2 ;;
    --set) sets+=(--set "$2"); shift 2 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "ablation_27.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
nice_cmd=(nice -n "${VSL_NICE:-10}")
vsl="build/vsl"
[[ -x "$vsl" ]] || { echo "ablation_27.sh: $vsl not built" >&2; exit 2; }
mkdir -p "$root"
# `--set` overrides appear in this form in each run's args.txt (re-use check).
args_text="${sets[*]:-}"

bound=$("$vsl" analyze --config "$config" "${sets[@]}" | sed -n 's/^throughput_gain_bound_pct=//p')
[[ -n "$bound" ]] || { echo "ablation_27.sh: vsl analyze printed no bound" >&2; exit 1; }

rows=()
for s in $seeds; do
  run="$root/${label}_s$s"
  if [[ -f "$run/policy.pt" && -f "$run/args.txt" && "$(cat "$run/args.txt")" == "$args_text" ]]; then
    wall="(re-used)"
  else
    rm -rf "$run"
    t0=$(date +%s.%N)
    "${nice_cmd[@]}" "$vsl" train --config "$config" --quiet --set train.seed="$s" "${sets[@]}" \
      --set output.run_dir="\"$run\"" > "$root/${label}_s$s.train.log" 2>&1
    t1=$(date +%s.%N)
    "$vsl" export --checkpoint "$run" --out "$run/policy.pt" > /dev/null
    printf '%s' "$args_text" > "$run/args.txt"
    wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.0f s", b - a }')
  fi
  csv="$run/eval_s${eval_seed}_e${episodes}.csv"
  "${nice_cmd[@]}" "$vsl" evaluate --config "$config" "${sets[@]}" --policy "$run/policy.pt" \
    --baseline none --baseline sweep --episodes "$episodes" --seed "$eval_seed" --train-seed 1 \
    --no-figures --out "$run/eval_s${eval_seed}_e${episodes}.h5" --summary-csv "$csv" \
    > "$run/eval_s${eval_seed}_e${episodes}.log"
  # Columns of the summary CSV (envs/evaluation_report.h): 6 throughput_vs_none_pct,
  # 7 pct_of_best_constant_in_sample, 8 pct_of_constant_picked_on_training_seeds.
  row=$(awk -F, '$1 == "policy" { print $2, $6, $7, $8 }' "$csv")
  best=$(sed -n 's/^# best constant \(constant:[0-9.]*\).*/\1/p' "$run/eval_s${eval_seed}_e${episodes}.log")
  rows+=("$s $row")
  read -r thr vs pct pct_train <<< "$row"
  share=$(awk -v v="$vs" -v b="$bound" 'BEGIN { printf "%.0f", 100 * v / b }')
  printf 'seed %s: %s veh/h, %.2f%% of the best constant (%s), %.2f%% of the training-seed pick, %+.2f%% vs none, %s%% of the bound; training %s\n' \
    "$s" "$thr" "$pct" "$best" "$pct_train" "$vs" "$share" "$wall"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$label" "$eval_seed" "$episodes" "$s" "$thr" \
    "$pct" "$pct_train" "$vs" "$bound" "$args_text" >> "$root/ablation.tsv"
done

printf '%s\n' "${rows[@]}" | awk -v b="$bound" -v l="$label" -v es="$eval_seed" -v ep="$episodes" '
  { n++; pct[n] = $4; vs[n] = $3; sp += $4; sv += $3
    if (n == 1 || $4 < lo) lo = $4; if (n == 1 || $4 > hi) hi = $4 }
  END {
    mp = sp / n; mv = sv / n; ss = 0
    for (i = 1; i <= n; i++) ss += (pct[i] - mp) ^ 2
    sd = n > 1 ? sqrt(ss / (n - 1)) : 0
    printf "%s (seed %s, %s episodes): mean %.2f%% of the best constant (min %.2f, max %.2f, sd %.2f), mean %+.2f%% vs none = %.0f%% of the bound (+%s%%)\n",
      l, es, ep, mp, lo, hi, sd, mv, 100 * mv / b, b }'
