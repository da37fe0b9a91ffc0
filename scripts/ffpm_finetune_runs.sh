#!/usr/bin/env bash
# Force model v2 (issue 17): the shipped FFPM fine-tuned on coverage data, on each sensor build,
# behind docs/results/ffpm_finetune.md.
#
#   scripts/ffpm_finetune_runs.sh [STEP ...]   STEP: datasets finetune evaluate loop
#                                               (default: all, in that order)
#
# The equal-budget rows of docs/results/ffpm_v2.md start from fresh weights and get 15 min each;
# these two runs start from the shipped model (models/ffpm_t4.pt: about 170 min on 2 threads of
# PID-VA data on tactip-v1) and continue it for a longer cap on the driver mix of issue 17's
# item 1 (`--drivers coverage`), one torch thread each, side by side on a 2-core machine:
#
# - v1cov: tactip-v1 (the default sensor), the coverage mix (data/v1cov) plus the legacy
#   PID-VA recording the shipped model was trained on (data/ffpm_sim64's train split), so that
#   the states it already knew stay in; validated and tested on data/v1cov's splits.
# - v2ft: tactip-v2 (skin memory and drift), data/v2/sim64 + data/v2/sim64_extra, exactly the
#   equal-budget rows' windows, validated and tested on data/v2/sim64's splits.
#
# A fine-tuned model is not an equal-budget row (it inherits its parent's training), so it is
# reported beside Table I, not in it. Each command's output goes to data/logs/NAME.log and its
# wall time to data/logs/walltimes.tsv.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PY:-.venv/bin/python}
TG=${TG:-.venv/bin/tactile-gym}
LOGS=data/logs
MINUTES=${MINUTES:-110}
mkdir -p "$LOGS" models/coverage

# shellcheck source=scripts/step.sh
source scripts/step.sh

datasets() {
    # The legacy recording (the shipped model's own data; the same command as ffpm_runs.sh's).
    step dataset_sim64 "$TG" dataset record --out data/ffpm_sim64 --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 4 --seed 0 --frames-per-second 50 --resolution 64 --quiet
    # tactip-v1 coverage: the v2 recipe (scripts/ffpm_v2_runs.sh datasets) on the default sensor.
    step v1cov_sim64 "$TG" dataset record --out data/v1cov/sim64 --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 4 --seed 0 --frames-per-second 50 --resolution 64 \
        --drivers coverage --quiet
    step v1cov_sim64_extra "$TG" dataset record --out data/v1cov/sim64_extra --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 6 --seed 1 --frames-per-second 50 --resolution 64 \
        --drivers coverage --val-frac 0 --test-frac 0 --quiet
    scripts/ffpm_v2_runs.sh datasets
}

finetune() {
    local common=(--arch ffpm --frames 4 --cnn-width 0.5 --init-from models/ffpm_t4.pt --lr 3e-4
        --epochs 40 --seed 0 --threads 1 --max-minutes "$MINUTES" --quiet)
    step ffpm_t4_v1cov "$TG" train-ffpm --data data/v1cov/sim64 --extra-train data/v1cov/sim64_extra \
        --extra-train data/ffpm_sim64 --out models/coverage/ffpm_t4_v1cov.onnx "${common[@]}" &
    step ffpm_t4_v2ft "$TG" train-ffpm --data data/v2/sim64 --extra-train data/v2/sim64_extra \
        --out models/coverage/ffpm_t4_v2ft.onnx "${common[@]}" &
    wait
}

evaluate() {
    # Every model on every test split it can be scored on, the shipped one and the 15 min v2
    # row beside them (scripts/ffpm_finetune_report.py has the list).
    step finetune_report "$PY" scripts/ffpm_finetune_report.py --out docs/results/ffpm_finetune.md
}

loop() {
    local controllers=pid-va,admittance,force-pi,ppo-residual-fs4-oracle,ppo-residual-fs4-ft,sac-residual-fs4-oracle,ppo-velocity-fs4-oracle,p-law,p-law:0.02,random-velocity
    step loop_v1cov "$PY" -m tactile_gym.ffpm.loop_report --model models/coverage/ffpm_t4_v1cov.onnx \
        --controllers "$controllers" --episodes 2 --seed 0 --json docs/results/ffpm_loop_v1cov.json \
        --report docs/results/ffpm_loop_v1cov.md --quiet \
        --note "The shipped FFPM fine-tuned on tactip-v1 coverage data (models/coverage/ffpm_t4_v1cov, scripts/ffpm_finetune_runs.sh), on the default sensor (tactip-v1)."
    # The shipped model on the same cells: the baseline of the v1cov rows.
    step loop_shipped_v1 "$PY" -m tactile_gym.ffpm.loop_report --controllers "$controllers" \
        --episodes 2 --seed 0 --json docs/results/ffpm_loop_v1cov_base.json \
        --report docs/results/ffpm_loop_v1cov_base.md --quiet \
        --note "The shipped FFPM (models/ffpm_t4) on the cells of docs/results/ffpm_loop_v1cov.md: its baseline (scripts/ffpm_finetune_runs.sh)."
    step loop_v2ft "$PY" -m tactile_gym.ffpm.loop_report --model models/coverage/ffpm_t4_v2ft.onnx \
        --sensor tactip-v2 --controllers "$controllers" --episodes 2 --seed 0 \
        --json docs/results/ffpm_loop_v2ft.json --report docs/results/ffpm_loop_v2ft.md --quiet \
        --note "The shipped FFPM fine-tuned on tactip-v2 coverage data (models/coverage/ffpm_t4_v2ft, scripts/ffpm_finetune_runs.sh), on the tactip-v2 sensor."
}

steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(datasets finetune evaluate loop)
for s in "${steps[@]}"; do
    case $s in
        datasets | finetune | evaluate | loop) "$s" ;;
        *) echo "unknown step $s" >&2; exit 2 ;;
    esac
done
