#!/usr/bin/env bash
# Force model v2 (issue 17, item 2): every Table I model retrained on a memory sensor build, on
# the same data, at the same budget (15 min of training on one CPU thread each), behind
# docs/results/ffpm_v2.md (tactip-v2) and docs/results/ffpm_v3.md (tactip-v3).
#
#   [SENSOR=tactip-v3] scripts/ffpm_v2_runs.sh [STEP ...]
#       STEP: datasets table1 ablations (= table2 table3) seeds report ewrc loop heldout
#       (default: all but ewrc and heldout, in that order). SENSOR (default tactip-v2) picks
#       the build; its tag (v2, v3) names the data (data/TAG), the models (models/TAG), the
#       logs (TAG_*) and the reports.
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
SENSOR=${SENSOR:-tactip-v2}
case $SENSOR in
    tactip-v2 | tactip-v3) TAG=${SENSOR#tactip-} ;;
    *) echo "SENSOR must be tactip-v2 or tactip-v3, not $SENSOR" >&2; exit 2 ;;
esac
LOGS=data/logs
OUT=models/$TAG
DATA=data/$TAG
mkdir -p "$LOGS" "$OUT" "$DATA"

# shellcheck source=scripts/step.sh
source scripts/step.sh

datasets() {
    "$PY" -c "import json; from tactile_gym.config import sensor_preset; \
json.dump(sensor_preset('$SENSOR'), open('$DATA/tactip_$TAG.json', 'w'), indent=1)"
    # 128 episodes, 24.4k frames, with train / val / test splits (episodes, hence plates, apart).
    step ${TAG}_sim64 "$TG" dataset record --out "$DATA/sim64" --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 4 --seed 0 --frames-per-second 50 --resolution 64 \
        --drivers coverage --config "$DATA/tactip_$TAG.json" --quiet
    # 192 more episodes with their own master seed, all in the train split.
    step ${TAG}_sim64_extra "$TG" dataset record --out "$DATA/sim64_extra" --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 6 --seed 1 --frames-per-second 50 --resolution 64 \
        --drivers coverage --config "$DATA/tactip_$TAG.json" --val-frac 0 --test-frac 0 --quiet
}

# train NAME ARGS...: one Table I row at the shared budget.
train() {
    local name=$1
    shift
    step "${TAG}_$name" "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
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

# Table II: the frame count T (its T = 4 row is Table I's FFPM).
table2() {
    train ffpm_t1 --arch ffpm --frames 1 --cnn-width 0.5 &
    train ffpm_t2 --arch ffpm --frames 2 --cnn-width 0.5 &
    wait
    train ffpm_t8 --arch ffpm --frames 8 --cnn-width 0.5 &
    train ffpm_t16 --arch ffpm --frames 16 --cnn-width 0.5 &
    wait
}

# Table III: flow extractor x attention, and a second seed of FFPM beside the last row.
table3() {
    train ffpm_no_extractor --arch ffpm --frames 4 --cnn-width 0.5 --no-extractor &
    train ffpm_no_attention --arch ffpm --frames 4 --cnn-width 0.5 --no-attention &
    wait
    train ffpm_neither --arch ffpm --frames 4 --cnn-width 0.5 --no-extractor --no-attention &
    step ${TAG}_ffpm_t4_seed1 "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
        --out "$OUT/ffpm_t4_seed1.onnx" --epochs 40 --seed 1 --threads 1 --max-minutes 15 --quiet \
        --arch ffpm --frames 4 --cnn-width 0.5 &
    wait
}

ablations() {
    table2
    table3
}

seeds() {
    # Another seed of FFPM and of its closest baseline (CNN-GRU), side by side: whether FFPM's
    # lead over CNN-GRU is larger than the spread between seeds.
    step ${TAG}_ffpm_t4_seed2 "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
        --out "$OUT/ffpm_t4_seed2.onnx" --epochs 40 --seed 2 --threads 1 --max-minutes 15 --quiet \
        --arch ffpm --frames 4 --cnn-width 0.5 &
    step ${TAG}_cnn_gru_seed1 "$TG" train-ffpm --data "$DATA/sim64" --extra-train "$DATA/sim64_extra" \
        --out "$OUT/cnn_gru_seed1.onnx" --epochs 40 --seed 1 --threads 1 --max-minutes 15 --quiet \
        --arch cnn-gru --frames 4 --cnn-width 0.5 &
    wait
}

heldout() {
    # Held-out sliding speeds and seeds (issue 17's R² >= 0.99 check, run here): 35 and 120
    # mm/s, master seed 7, the same driver mix, all episodes in one split (train, by name only:
    # no model saw them). FFPM and CNN-GRU scored on it, each JSON under docs/results/.
    step "${TAG}_heldout" "$TG" dataset record --out "$DATA/heldout" --trajectory line,circle \
        --speed-mm-s 35,120 --episodes 2 --seed 7 --frames-per-second 50 --resolution 64 \
        --drivers coverage --config "$DATA/tactip_$TAG.json" --val-frac 0 --test-frac 0 --quiet
    local model
    for model in ffpm_t4 cnn_gru; do
        step "${TAG}_heldout_$model" "$TG" eval-ffpm --data "$DATA/heldout" --split train \
            --model "$OUT/$model.onnx" --threads 1 --json
        # --json prints the result as the log's last line.
        into "docs/results/ffpm_${TAG}_heldout_$model.json" tail -n 1 "$LOGS/${TAG}_heldout_$model.log"
    done
}

report() {
    local note
    case $TAG in
        v2) note="Every row trained on 1 torch thread beside one other process on the other core (its pair, or for the FFPM row the pytest suite): the first FFPM run shared its core with other work of this session and saw 30 % fewer windows (69,683, test MAE 0.340 N; its record is models/v2/attempts/ffpm_t4_contended.json), so it was rerun and the rerun is the row here." ;;
        *) note="On $SENSOR frames (SENSOR=$SENSOR scripts/ffpm_v2_runs.sh). Every row trained on 1 torch thread beside its pair of the same step on the other core, with no other training or test run beside it." ;;
    esac
    step "${TAG}_report" "$TG" report equal-budget --models "$OUT" --data "$DATA/sim64" \
        --reference models/ffpm_t4.onnx --out "docs/results/ffpm_$TAG.md" --threads 1 --quiet \
        --note "$note"
}

ewrc() {
    # EWRC tuned for Table I's FFPM on validation (alpha and K on the val split, beta and the
    # prediction steps on loop rollouts with validation seeds), scored on the test split and in
    # the loop: docs/results/ewrc_tune_v2.md, ewrc_tune_v3_coverage.md (ewrc_tune_v3.md is the
    # v3 rough recipe's, scripts/fig1c_runs.sh v3_ewrc).
    local name=ewrc_tune_$TAG
    [ "$TAG" = v2 ] || name=${name}_coverage
    step "${TAG}_ewrc" "$TG" ewrc-tune --data "$DATA/sim64" --model "$OUT/ffpm_t4.onnx" \
        --sensor "$SENSOR" --tracks line --episodes 2 --val-episodes 1 --seed 0 \
        --json "docs/results/$name.json" --report "docs/results/$name.md" \
        --note "FFPM trained for 15 min on $SENSOR frames ($OUT/ffpm_t4, scripts/ffpm_v2_runs.sh; its ONNX file is not committed: rerun that script's table1 step to make it); dataset $DATA/sim64 (its val and test splits), loop rollouts on $SENSOR."
}

loop() {
    # Table I's FFPM in the loop on its sensor build (docs/results/ffpm_loop_TAG.md): the
    # built-in laws, the P law and random velocity on the true force, and the shipped policies
    # whose observation needs no force model (oracle, ft), at 2 / 5 / 10 / 15 %.
    step "${TAG}_loop" "$PY" -m tactile_gym.ffpm.loop_report --model "$OUT/ffpm_t4.onnx" --sensor "$SENSOR" \
        --controllers pid-va,admittance,force-pi,ppo-residual-fs4-oracle,ppo-residual-fs4-ft,sac-residual-fs4-oracle,ppo-velocity-fs4-oracle,p-law,p-law:0.02,random-velocity \
        --episodes 2 --seed 0 --json "docs/results/ffpm_loop_$TAG.json" --report "docs/results/ffpm_loop_$TAG.md" --quiet \
        --note "FFPM trained for 15 min on $SENSOR frames ($OUT/ffpm_t4, scripts/ffpm_v2_runs.sh), on the $SENSOR sensor."
}

steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(datasets table1 ablations seeds report loop)
for s in "${steps[@]}"; do
    case $s in
        datasets | table1 | table2 | table3 | ablations | seeds | heldout | report | ewrc | loop) "$s" ;;
        *) echo "unknown step $s" >&2; exit 2 ;;
    esac
done
