#!/usr/bin/env bash
# GSAC (D = 1) against SAC on Pendulum-v1 through the zoo command line, then `sb3-delayed plot`.
# Usage: benchmarks/zoo_pendulum.sh [STEPS] [SEEDS...]   (default: 6000 steps, seeds 0 1 2)
# Writes results/zoo/pendulum_gsac_vs_sac.png and results/zoo/COMMAND.txt; logs in logs/zoo_pendulum/.
set -euo pipefail
STEPS=${1:-6000}
shift || true
SEEDS=${*:-0 1 2}
CLI=${SB3_DELAYED:-.venv/bin/sb3-delayed}
LOGS=logs/zoo_pendulum
OUT=results/zoo
mkdir -p "$OUT"
start=$(date +%s)
for seed in $SEEDS; do
    for algo in gsac sac; do
        "$CLI" train --algo "$algo" --env Pendulum-v1 -n "$STEPS" --seed "$seed" -f "$LOGS" \
            --eval-freq 1000 --eval-episodes 5 --num-threads 1 --verbose 0 > /dev/null
    done
done
"$CLI" plot -f "$LOGS" -e Pendulum-v1 -o "$OUT/pendulum_gsac_vs_sac.png" | tee "$OUT/pendulum_summary.txt"
wall=$(( $(date +%s) - start ))
echo "benchmarks/zoo_pendulum.sh $STEPS $SEEDS  (wall time ${wall} s)" > "$OUT/COMMAND.txt"
echo "wall time: ${wall} s"
