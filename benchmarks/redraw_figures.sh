#!/usr/bin/env bash
# Redraw the committed figures and tables of every study from its committed data (no training):
# the compare reports with the arms named in words, the maze summaries, the at-a-glance figure.
#   bash benchmarks/redraw_figures.sh          (from the repository root, the venv's sb3-delayed on PATH
#                                               or SB3_DELAYED / PYTHON set)
set -euo pipefail
S=${SB3_DELAYED:-sb3-delayed}
P=${PYTHON:-python}
SAC="sac=SAC (gamma 0.99)"
G995="sac_g995=SAC (gamma 0.995)"
DEFAULT="gsac_d1_w01=GSAC default (Phi_0 + 0.1 Phi_1)"
PHI1="gsac_d1=GSAC, the paper's Phi_1"

report() {  # report FOLDER [options...]: also records the command in the output folder
    local folder=$1 out=$1
    shift
    local args=("$@")
    for ((i = 0; i < ${#args[@]}; i++)); do [[ ${args[i]} == --out ]] && out=${args[i + 1]}; done
    "$S" report "$folder" "$@" > /dev/null
    printf '%q ' sb3-delayed report "$folder" "$@" | sed 's/ $/\n/' > "$out/COMMAND_report.txt"
}

report results/matmul_precision --budgets 10000 20000 --baseline gsac_d1 \
    --labels "gsac_d1=GSAC D=1, float32 products" "gsac_d1_bf16=GSAC D=1, bf16 products"
report results/mountaincar --labels "sac=SAC (rl-zoo entry, gamma 0.9999)" "gsac=GSAC default" \
    "gsac_episode=GSAC, criterion counted from the episode start" \
    "sac_noent=SAC, targets without the entropy bonus" \
    "sac_noent_n8=SAC, targets without the entropy bonus, 8-step targets" \
    "gsac_toward_noent=GSAC D=3 toward gamma 0.99999, targets without the bonus"
report results/mujoco --labels "sac=SAC (paper settings)" "gsac_d1=GSAC D=1 (paper settings)" \
    "gsac_d2=GSAC D=2 (paper settings)" "gsac_d1_mass=GSAC D=1, entropy_scale=mass" \
    "gsac_d2_mass=GSAC D=2, entropy_scale=mass"
report results/mujoco_auto_alpha --labels "sac=SAC" "gsac_d1=GSAC D=1" "gsac_d1_mass=GSAC D=1, entropy_scale=mass"
report results/mujoco_default --arms sac gsac_d1 gsac_d1_w01 --labels "$SAC" "$PHI1" "$DEFAULT"
report results/mujoco_default --arms sac gsac_d1 --budgets 50000 --out results/mujoco_default/defaults_50k \
    --labels "$SAC" "$PHI1"
report results/mujoco_default --arms sac sac_g995 gsac_d1_w01 --budgets 50000 100000 \
    --out results/mujoco_default/g995_100k --labels "$SAC" "$G995" "$DEFAULT"
report results/mujoco_default --arms sac sac_g995 gsac_d1_w01 --budgets 50000 100000 --baseline sac_g995 \
    --out results/mujoco_default/g995_100k/over_sac_g995 --labels "$SAC" "$G995" "$DEFAULT"
report results/mujoco_default --arms sac gsac_d1_w01 --budgets 50000 100000 --out results/mujoco_default/w01_100k \
    --labels "$SAC" "$DEFAULT"
report results/mujoco_default --arms sac gsac_d1 gsac_d1_w01 --budgets 50000 --out results/mujoco_default/w01_50k \
    --labels "$SAC" "$PHI1" "$DEFAULT"
report results/pointmaze_medium --gym-packages gymnasium_robotics --labels "$SAC" "gsac=GSAC default" \
    "sac_matched=SAC (gamma 0.9947, GSAC's mean horizon)"
report results/fetch_reach --gym-packages gymnasium_robotics --labels "sac=SAC (rl-zoo entry, gamma 0.95)" \
    "gsac=GSAC default (same entry)" "tqc=TQC (rl-zoo entry)"

$P benchmarks/mazes.py --out results/mazes --steps 30000 --summary-only
$P benchmarks/mazes.py --goal-payment every_step --out results/mazes_every_step --steps 30000 --summary-only
$P benchmarks/mazes.py --goal-payment every_step --out results/mazes_every_step_50k --steps 100000 \
    --summary-only --summary-tag _100k
$P benchmarks/mazes.py --goal-payment every_step --out results/mazes_every_step_50k --steps 50000 \
    --summary-only --summary-tag _50k
$P benchmarks/mazes.py --goal-payment once --out results/mazes_once_100k --steps 100000 --summary-only
$P benchmarks/mazes.py --goal-payment once_terminal --out results/mazes_once_terminal_100k --steps 100000 --summary-only
$P benchmarks/mazes.py --goal-payment once_terminal --out results/mazes_once_terminal_100k --steps 50000 \
    --summary-only --summary-tag _50k

"$S" report --at-a-glance results/at_a_glance/tasks.yml > /dev/null
