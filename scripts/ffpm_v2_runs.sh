#!/usr/bin/env bash
# Force model v2 (issue 17, item 2): every Table I model retrained on the tactip-v2 sensor, on
# the same data, at the same budget (15 min of training on one CPU thread each), behind
# docs/results/ffpm_v2.md.
#
#   scripts/ffpm_v2_runs.sh [STEP ...]     STEP: datasets table1 ablations seeds report loop
#                                           (default: all, in that order)
#
# Sized for a shared 2-core CPU machine with no GPU: two trainings side by side, one torch thread
# each, so every row gets the same compute. Every row sees the same windows (the coverage
# driver mix of `dataset record --drivers coverage` on tactip-v2, line and circle at 20-150
# mm/s: data/v2/sim64's train split plus data/v2/sim64_extra) and is scored on data/v2/sim64's
# test split. The MobileNetV3-Small rows (FFPM, CNN, CNN-GRU, CNN-ViT) all use width 0.5, the
# shipped FFPM's. --epochs 40 is never reached: the 15 min cap binds for every row and the
# cosine schedule follows it. Tables II (T = 1, 2, 4, 8, 16) and III (flow extractor x
# attention) are FFPM runs at the same budget; their T = 4 / "both" row is Table I's FFPM, and
# a second seed of it pairs with the last ablation (it says how far two seeds of one recipe
# differ). Wall times: datasets 33 s + ~80 s; table1 three pairs and ablations four pairs of
# ~17 min each (15 min of training, then the last validation and the export). Each command's output goes to
# data/logs/NAME.log and its wall time to data/logs/walltimes.tsv.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PY:-.venv/bin/python}
TG=${TG:-.venv/bin/tactile-gym}
LOGS=data/logs
OUT=models/v2
DATA=data/v2
mkdir -p "$LOGS" "$OUT" "$DATA"

# shellcheck source=scripts/step.sh
source scripts/step.sh

datasets() {
    "$PY" -c "import json; from tactile_gym.config import sensor_preset; \
json.dump(sensor_preset('tactip-v2'), open('$DATA/tactip_v2.json', 'w'), indent=1)"
    # 128 episodes, 24.4k frames, with train / val / test splits (episodes, hence plates, apart).
    step v2_sim64 "$TG" dataset record --out "$DATA/sim64" --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 4 --seed 0 --frames-per-second 50 --resolution 64 \
        --drivers coverage --config "$DATA/tactip_v2.json" --quiet
    # 192 more episodes with their own master seed, all in the train split.
    step v2_sim64_extra "$TG" dataset record --out "$DATA/sim64_extra" --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 6 --seed 1 --frames-per-second 50 --resolution 64 \
        --drivers coverage --config "$DATA/tactip_v2.json" --val-frac 0 --test-frac 0 --quiet
}

# train NAME ARGS...: one Table I row at the shared budget.
train() {
    local name=$1
    shift
    step "v2_$name" "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
        --out "$OUT/$name.onnx" --epochs 40 --seed 0 --threads 1 --max-minutes 15 --quiet "$@"
}

table1() {
    train ffpm_t4 --arch ffpm --frames 4 --cnn-width 0.5 &
    train mamba_sea --arch mamba-sea --frames 4 &
    wait
    train cnn_gru --arch cnn-gru --frames 4 --cnn-width 0.5 &
    train cnn_vit --arch cnn-vit --frames 4 --cnn-width 0.5 &
    wait
    train cnn --arch cnn --frames 1 --cnn-width 0.5 &
    train efficientvit --arch efficientvit --frames 1 &
    wait
}

ablations() {
    train ffpm_t1 --arch ffpm --frames 1 --cnn-width 0.5 &
    train ffpm_t2 --arch ffpm --frames 2 --cnn-width 0.5 &
    wait
    train ffpm_t8 --arch ffpm --frames 8 --cnn-width 0.5 &
    train ffpm_t16 --arch ffpm --frames 16 --cnn-width 0.5 &
    wait
    train ffpm_no_extractor --arch ffpm --frames 4 --cnn-width 0.5 --no-extractor &
    train ffpm_no_attention --arch ffpm --frames 4 --cnn-width 0.5 --no-attention &
    wait
    train ffpm_neither --arch ffpm --frames 4 --cnn-width 0.5 --no-extractor --no-attention &
    step v2_ffpm_t4_seed1 "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
        --out "$OUT/ffpm_t4_seed1.onnx" --epochs 40 --seed 1 --threads 1 --max-minutes 15 --quiet \
        --arch ffpm --frames 4 --cnn-width 0.5 &
    wait
}

seeds() {
    # Another seed of FFPM and of its closest baseline (CNN-GRU), side by side: whether FFPM's
    # lead over CNN-GRU is larger than the spread between seeds.
    step v2_ffpm_t4_seed2 "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
        --out "$OUT/ffpm_t4_seed2.onnx" --epochs 40 --seed 2 --threads 1 --max-minutes 15 --quiet \
        --arch ffpm --frames 4 --cnn-width 0.5 &
    step v2_cnn_gru_seed1 "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
        --out "$OUT/cnn_gru_seed1.onnx" --epochs 40 --seed 1 --threads 1 --max-minutes 15 --quiet \
        --arch cnn-gru --frames 4 --cnn-width 0.5 &
    wait
}
report() {
    step v2_report "$TG" report equal-budget --models "$OUT" --data "$DATA/sim64" \
        --reference models/ffpm_t4.onnx --out docs/results/ffpm_v2.md --threads 1 --quiet \
        --note "Every row trained on 1 torch thread beside one other process on the other core (its pair, or for the FFPM row the pytest suite): the first FFPM run shared its core with other work of this session and saw 30 % fewer windows (69,683, test MAE 0.340 N; its record is models/v2/attempts/ffpm_t4_contended.json), so it was rerun and the rerun is the row here."
}

loop() {
    # Table I's FFPM in the loop on tactip-v2 (docs/results/ffpm_loop_v2.md): the built-in laws,
    # the P law and random velocity on the true force, and the shipped policies whose
    # observation needs no force model (oracle, ft), at 2 / 5 / 10 / 15 %.
    step v2_loop "$PY" -m tactile_gym.ffpm.loop_report --model "$OUT/ffpm_t4.onnx" --sensor tactip-v2 \
        --controllers pid-va,admittance,force-pi,ppo-residual-fs4-oracle,ppo-residual-fs4-ft,sac-residual-fs4-oracle,ppo-velocity-fs4-oracle,p-law,p-law:0.02,random-velocity \
        --episodes 2 --seed 0 --json docs/results/ffpm_loop_v2.json --report docs/results/ffpm_loop_v2.md --quiet \
        --note "FFPM trained for 15 min on tactip-v2 frames (models/v2/ffpm_t4, scripts/ffpm_v2_runs.sh), on the tactip-v2 sensor."
}

steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(datasets table1 ablations seeds report loop)
for s in "${steps[@]}"; do
    case $s in
        datasets | table1 | ablations | seeds | report | loop) "$s" ;;
        *) echo "unknown step $s" >&2; exit 2 ;;
    esac
done
