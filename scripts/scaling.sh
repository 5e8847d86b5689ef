#!/usr/bin/env bash
# Scaling of distributed training (docs/distributed.md): env steps/s and wall time
# to the same number of steps on 1 and 2 ranks, the time inside the collectives per update,
# and a projection to 8-64 ranks from the measured compute / communication split.
#
# Layouts (RANKSxENVS per rank): 1x16 (configs/default.toml as it is), 2x8 (the same 16 envs
# split over 2 ranks: strong scaling) and 2x16 (16 envs per rank: weak scaling). Each layout
# runs `--rounds` times, interleaved, for --steps steps (evaluation off, one checkpoint at the
# end); the figures are the medians. The machine's load is printed: on a shared machine only
# ratios within one run of this script mean anything.
#
# Usage: scripts/scaling.sh [--steps N] [--rounds R] [--layouts "1x16 2x8 2x16"]
#                           [--alpha-us A] [--bandwidth-gbs B] [--vsl BINARY]
# --alpha-us / --bandwidth-gbs: the per-message latency and bandwidth of the cluster network
# assumed by the projection (default 50 us and 1 GB/s, TCP over 10 GbE).
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=28800
ROUNDS=2
LAYOUTS="1x16 2x8 2x16"
ALPHA_US=50
BW_GBS=1
VSL=build/vsl
CONFIG=configs/default.toml
while [ $# -gt 0 ]; do
  case "$1" in
    --steps) STEPS="$2"; shift 2 ;;
    --rounds) ROUNDS="$2"; shift 2 ;;
    --layouts) LAYOUTS="$2"; shift 2 ;;
    --alpha-us) ALPHA_US="$2"; shift 2 ;;
    --bandwidth-gbs) BW_GBS="$2"; shift 2 ;;
    --vsl) VSL="$2"; shift 2 ;;
    *) echo "scaling: unknown option $1" >&2; exit 2 ;;
  esac
done
OUT=$(mktemp -d /tmp/vsl_scaling.XXXXXX)
trap 'rm -rf "$OUT"' EXIT
echo "# $(date -u +%FT%TZ) $(uname -n), $(nproc) cores; load before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# round layout updates steps train_s steps_per_s allreduce_ms_per_update allgather_ms_per_update"
for round in $(seq "$ROUNDS"); do
  for layout in $LAYOUTS; do
    ranks=${layout%x*}
    envs=${layout#*x}
    run="$OUT/${layout}_$round"
    msg=$("$VSL" train --config "$CONFIG" --quiet --nproc "$ranks" --set "output.run_dir=\"$run\"" \
      --set "train.num_envs=$envs" --set "train.total_steps=$STEPS" \
      --set train.eval_every_updates=0 --set train.checkpoint_every_updates=0 2>/dev/null |
      grep "training complete")
    last=$(tail -n 1 "$run/metrics.csv")
    updates=$(echo "$last" | cut -d, -f1)
    steps=$(echo "$last" | cut -d, -f2)
    train_s=$(echo "$last" | cut -d, -f14)  # wall_s: the updates' time, without start-up
    ar=$(echo "$msg" | sed -nE 's/.*all-reduce ([0-9.]+) ms\/update.*/\1/p')
    ag=$(echo "$msg" | sed -nE 's/.*all-gather ([0-9.]+) ms\/update.*/\1/p')
    printf "%s %s %s %s %.2f %.0f %s %s\n" "$round" "$layout" "$updates" "$steps" "$train_s" \
      "$(echo "$steps / $train_s" | bc -l)" "${ar:-0}" "${ag:-0}"
  done
done | tee "$OUT/rows.txt"
echo "# load after: $(cut -d' ' -f1-3 /proc/loadavg)"

# Medians per layout, then the projection. Per update on W ranks of E envs (weak scaling):
#   T(W) = T_compute + k_ar * (2 (W-1) alpha + 2 (W-1)/W * n_ar / B)    ring all-reduces
#                    + k_ag * ((W-1) alpha + (W-1) * m_ag / B)          ring all-gathers
# k_ar = ppo_epochs * minibatches gradient all-reduces + ppo_epochs advantage-statistics
# all-reduces + 1 stop flag; n_ar = 4 bytes * (parameters + 6); k_ag = n_steps all-gathers of
# m_ag = E * (obs_dim + 5) * 8 bytes per rank. T_compute: the 2-rank run's update time less
# its measured time in the collectives.
awk -v alpha_us="$ALPHA_US" -v bw_gbs="$BW_GBS" '
  function median(a, n,   i, j, t) {
    for (i = 1; i <= n; i++) for (j = i + 1; j <= n; j++) if (a[j] < a[i]) { t = a[i]; a[i] = a[j]; a[j] = t }
    return n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2
  }
  { k = $2; n[k]++; up[k] = $3; st[k] = $4; ts[k, n[k]] = $5; sps[k, n[k]] = $6;
    ar[k, n[k]] = $7; ag[k, n[k]] = $8 }
  END {
    print "# medians: layout updates steps train_s steps_per_s allreduce_ms allgather_ms update_ms"
    for (k in n) {
      for (i = 1; i <= n[k]; i++) { a[i] = ts[k, i]; b[i] = sps[k, i]; c[i] = ar[k, i]; d[i] = ag[k, i] }
      T[k] = median(a, n[k]); S[k] = median(b, n[k]); AR[k] = median(c, n[k]); AG[k] = median(d, n[k])
      U[k] = 1000 * T[k] / up[k]
      printf "%s %d %d %.2f %.0f %.2f %.2f %.1f\n", k, up[k], st[k], T[k], S[k], AR[k], AG[k], U[k]
    }
    if (("1x16" in n) && ("2x16" in n)) {
      # Default corridor, [train] of configs/default.toml: 10 epochs x 4 minibatches, 45 steps,
      # obs_dim 13, hidden 64-64 actor and critic: 2 x (13*64+64 + 64*64+64 + 64+1) + 1 (log std)
      # = 10,243 parameters.
      epochs = 10; mbs = 4; nsteps = 45; obs = 13; E = 16; params = 10243
      kar = epochs * mbs + epochs + 1; nar = 4 * (params + 6); kag = nsteps; mag = E * (obs + 5) * 8
      comm2 = AR["2x16"] + AG["2x16"]; tc = U["2x16"] - comm2
      printf "# measured 2x16: %.1f ms per update = %.1f compute + %.1f in collectives (%.0f%%); 1x16: %.1f ms per update of half the steps\n", U["2x16"], tc, comm2, 100 * comm2 / U["2x16"], U["1x16"]
      printf "# PROJECTION (weak scaling, %d envs per rank, alpha %g us, %g GB/s; not measured):\n", E, alpha_us, bw_gbs
      print "# ranks comm_ms_per_update update_ms env_steps_per_s efficiency"
      lat = alpha_us / 1000.0; B = bw_gbs * 1e6  # ms, bytes per ms
      split("2 8 16 32 64", Ws, " ")
      for (i = 1; i <= 5; i++) {
        W = Ws[i]
        cm = kar * (2 * (W - 1) * lat + 2 * (W - 1) / W * nar / B) + kag * ((W - 1) * lat + (W - 1) * mag / B)
        printf "%d %.1f %.1f %.0f %.0f%%\n", W, cm, tc + cm, W * E * nsteps / ((tc + cm) / 1000), 100 * tc / (tc + cm)
      }
    }
  }' "$OUT/rows.txt"
