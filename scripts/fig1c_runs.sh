#!/usr/bin/env bash
# Issue 16's Fig. 1c check on PID-VA-only data, and the model-free check of where a single frame
# loses the force on tactip-v2, behind the "Fig. 1c on PID-VA-only data" and "Fig. 1c on a rough
# plate" sections of docs/results/sensor_memory.md.
#
#   scripts/fig1c_runs.sh [STEP ...]     STEP: datasets train check memory rivals baselines table2
#                                         table3 report
#                                         rough_data rough_cnn rough_ffpm rough_control rough_check
#                                         rough_slow rough_memory rough_lag rough_lag_ffpm
#                                         rough_plot v3_table1 v3_report v3_ewrc
#                                         (default: all, in that order)
#
# Why PID-VA only: docs/results/ffpm_v2.md's Fig. 1c rows come from the coverage driver mix
# (P / PI laws with too much gain, impacts, random velocity), whose fast force changes happen at
# every sliding speed; the paper's Fig. 1c slides under one force controller. So this records the
# v2 equal-budget recipe (scripts/ffpm_v2_runs.sh datasets) with `--drivers legacy` (PID-VA on a
# random force profile, the shipped model's recorder), trains the single-frame CNN and FFPM
# (T = 4) at that recipe's budget (15 min, one torch thread each, side by side on 2 cores) and
# scores both per speed with `ffpm.fig1c_check`; then two CNN-GRU seeds and two more FFPM seeds
# the same way (`rivals`), the rest of Table I (`baselines`) and `report equal-budget` on all.
# The rough_* steps are Fig. 1c's own experiment (a rough plate, no nuts; see rough_data). Wall
# times on a 2-core Zen 5 EPYC: datasets 50 s, train 16 min, check 12 s, memory 90 s, rivals
# 32 min, baselines 34 min, table2 33 min, table3 32 min, report 2 min, rough_data 2 min,
# rough_cnn, rough_ffpm (beside rough_control) and rough_slow 16-17 min each, rough_check 20 s,
# rough_memory 5 min, rough_lag 17 min, rough_lag_ffpm 16 min, rough_plot 3 s, v3_table1 35 min,
# v3_ewrc 90 s.
# Outputs: models/fig1c/*.json, models/fig1c_rough/*.json and models/fig1c_v3/*.json (training
# records; the ONNX files
# are not committed), docs/results/sensor_memory/fig1c_*.json and v{1,2}_slow_*.json,
# docs/results/sensor_memory/rough_memory_*.json, docs/results/ffpm_v2_pidva.md (.json); logs in data/logs.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PY:-.venv/bin/python}
TG=${TG:-.venv/bin/tactile-gym}
LOGS=data/logs
DATA=data/fig1c
OUT=models/fig1c
RES=docs/results/sensor_memory
mkdir -p "$LOGS" "$OUT" "$DATA" "$RES"

# shellcheck source=scripts/step.sh
source scripts/step.sh

# v2_config FILE [OVERRIDES_JSON ...]: the tactip-v2 preset with each override merged in, in
# order, as a file.
v2_config() {
    "$PY" -c "import functools, json, sys; from tactile_gym.config import deep_merge, sensor_preset; \
cfg = functools.reduce(deep_merge, map(json.loads, sys.argv[2:]), sensor_preset('tactip-v2')); \
json.dump(cfg, open(sys.argv[1], 'w'), indent=1)" "$@"
}

datasets() {
    v2_config "$DATA/tactip_v2.json"
    step fig1c_v2_pidva "$TG" dataset record --out "$DATA/v2_pidva" --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 4 --seed 0 --frames-per-second 50 --resolution 64 \
        --drivers legacy --config "$DATA/tactip_v2.json" --quiet
    step fig1c_v2_pidva_extra "$TG" dataset record --out "$DATA/v2_pidva_extra" --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 6 --seed 1 --frames-per-second 50 --resolution 64 \
        --drivers legacy --config "$DATA/tactip_v2.json" --val-frac 0 --test-frac 0 --quiet
}

# train_any NAME ARGS...: one row at the v2 equal-budget rows' budget (seed 0 unless ARGS has a
# --seed: argparse keeps the last); train_row: a MobileNetV3 row, at the shipped width 0.5.
train_any() {
    local name=$1
    shift
    step "fig1c_$name" "$TG" train-ffpm --data "$DATA/v2_pidva" --extra-train "$DATA/v2_pidva_extra" \
        --out "$OUT/$name.onnx" --epochs 40 --seed 0 --threads 1 --max-minutes 15 --quiet "$@"
}
train_row() {
    train_any "$1" --cnn-width 0.5 "${@:2}"
}

train() {
    train_row cnn --arch cnn --frames 1 &
    train_row ffpm_t4 --arch ffpm --frames 4 &
    wait
}

# FFPM's closest baseline on the v2 coverage data (CNN-GRU, two seeds) and two more FFPM seeds,
# on these data, at the same budget: whether FFPM's lead over CNN-GRU exceeds the seeds' spread.
rivals() {
    train_row cnn_gru --arch cnn-gru --frames 4 &
    train_row ffpm_t4_seed1 --arch ffpm --frames 4 --seed 1 &
    wait
    # A third FFPM seed and a second CNN-GRU seed, as docs/results/ffpm_v2.md has them.
    train_row cnn_gru_seed1 --arch cnn-gru --frames 4 --seed 1 &
    train_row ffpm_t4_seed2 --arch ffpm --frames 4 --seed 2 &
    wait
}

# The rest of Table I on these data, as ffpm_v2_runs.sh's table1 step trains them (Mamba-Sea and
# EfficientViT at their own widths), and a second single-frame CNN seed: how far the CNN's Fig. 1c
# numbers move between seeds.
baselines() {
    train_row cnn_vit --arch cnn-vit --frames 4 &
    train_any efficientvit --arch efficientvit --frames 1 &
    wait
    train_any mamba_sea --arch mamba-sea --frames 4 &
    train_row cnn_seed1 --arch cnn --frames 1 --seed 1 &
    wait
}

# Tables II (the frame count T) and III (flow extractor x attention) on these data, at the same
# budget: whether the coverage mix's ablations (docs/results/ffpm_v2.md) hold under one force
# controller. The last row had no other row beside it (its first 3 min: a one-worker validation
# benchmark of policy cards, scripts/benchmark_runs.sh).
table2() {
    train_row ffpm_t1 --arch ffpm --frames 1 &
    train_row ffpm_t2 --arch ffpm --frames 2 &
    wait
    train_row ffpm_t8 --arch ffpm --frames 8 &
    train_row ffpm_t16 --arch ffpm --frames 16 &
    wait
}

table3() {
    train_row ffpm_no_extractor --arch ffpm --frames 4 --no-extractor &
    train_row ffpm_no_attention --arch ffpm --frames 4 --no-attention &
    wait
    train_row ffpm_neither --arch ffpm --frames 4 --no-extractor --no-attention
}

check() {
    into "$RES/fig1c_pidva.json" "$PY" -m tactile_gym.ffpm.fig1c_check --data "$DATA/v2_pidva" \
        --model "cnn=$OUT/cnn.onnx" --model "ffpm_t4=$OUT/ffpm_t4.onnx"
}

# The model-free check (ffpm.frame_memory: ridge on principal components, 16 episodes per speed)
# on tactip-v2 with the target force changing every 12, 60 or 300 mm of sliding, and at 300 mm
# without the camera noise, then without the drifts too (then also without the shear creep, or
# without the 2 s Prony branch), and on tactip-v1 (the default sensor)
# at 300 mm: what a single frame misses at 20 mm/s, and what the windowed SSIM makes of it.
memory() {
    local quiet='{"camera": {"noise_std": 0.0}}'
    local no_drift='{"camera": {"lighting_drift": {"gain_std": 0.0, "tint_std": 0.0}},
                     "tactip": {"drift": {"temperature_std_k": 0.0}}}'
    local no_creep='{"tactip": {"skin_memory": {"shear_creep_share": 0.0}}}'
    local no_2s='{"tactip": {"skin_memory": {"branches":
                  [{"share": 0.3, "time_s": 0.05}, {"share": 0.15, "time_s": 0.2}]}}}'
    v2_config "$DATA/v2_noiseless.json" "$quiet"
    v2_config "$DATA/v2_still.json" "$quiet" "$no_drift"
    v2_config "$DATA/v2_still_no_creep.json" "$quiet" "$no_drift" "$no_creep"
    v2_config "$DATA/v2_still_no_2s.json" "$quiet" "$no_drift" "$no_2s"
    local run=("$PY" -m tactile_gym.ffpm.frame_memory --episodes 16 --equal-episodes --seed 0)
    for mm in 12 60 300; do
        step "fig1c_memory_${mm}mm" "${run[@]}" --segment-mm "$mm" --config "$(cat "$DATA/tactip_v2.json")" \
            --json "$RES/v2_slow_${mm}mm.json"
    done
    step fig1c_memory_noiseless "${run[@]}" --segment-mm 300 --config "$(cat "$DATA/v2_noiseless.json")" \
        --json "$RES/v2_slow_300mm_noiseless.json"
    step fig1c_memory_still "${run[@]}" --segment-mm 300 --config "$(cat "$DATA/v2_still.json")" \
        --json "$RES/v2_slow_300mm_still.json"
    step fig1c_memory_no_creep "${run[@]}" --segment-mm 300 --config "$(cat "$DATA/v2_still_no_creep.json")" \
        --json "$RES/v2_slow_300mm_still_no_creep.json"
    step fig1c_memory_no_2s "${run[@]}" --segment-mm 300 --config "$(cat "$DATA/v2_still_no_2s.json")" \
        --json "$RES/v2_slow_300mm_still_no_2s.json"
    step fig1c_memory_v1 "${run[@]}" --segment-mm 300 --json "$RES/v1_slow_300mm.json"
}

# Fig. 1c as the paper sets it up: the sensor slides over a rough plate (no nuts: their impacts
# at speed are Fig. 8's, and they dwarf the plate's force content), PID-VA holding a target
# that changes every ROUGH_MM of sliding, so the force's structure comes with the plate and its
# bandwidth grows with speed. The same recipe and budget as `datasets` and `train` otherwise; the
# check reports the SSIM over windows fixed in time and fixed in sliding distance
# (ffpm.fig1c_check's docstring). rough_data, rough_cnn (the single-frame CNN on each spacing, side
# by side), rough_ffpm (FFPM T = 4 on the first spacing, beside rough_control), rough_check.
ROUGH_MM=(${ROUGH_MM:-30 60})
ROUGH_OUT=models/fig1c_rough
no_nuts='{"nuts": {"nuts": []}}'

# rough_record NAME CONFIG MM: the rough recipe of spacing MM on sensor config CONFIG, as
# $DATA/NAME (train / val / test, seed 0) and $DATA/NAME_extra (train only, seed 1).
rough_record() {
    local name=$1 config=$2 mm=$3
    local common=(--trajectory line,circle --speed-mm-s 20,50,100,150 --frames-per-second 50
        --resolution 64 --drivers legacy --segment-mm "$mm" --config "$config" --quiet)
    step "fig1c_$name" "$TG" dataset record --out "$DATA/$name" --episodes 4 --seed 0 "${common[@]}"
    step "fig1c_${name}_extra" "$TG" dataset record --out "$DATA/${name}_extra" --episodes 6 \
        --seed 1 --val-frac 0 --test-frac 0 "${common[@]}"
}

# v1_no_nuts: $DATA/v1_no_nuts.json, the default sensor (tactip-v1) without nuts.
v1_no_nuts() {
    printf '%s\n' "$no_nuts" >"$DATA/v1_no_nuts.json"
}

rough_data() {
    v2_config "$DATA/v2_no_nuts.json" "$no_nuts"
    for mm in "${ROUGH_MM[@]}"; do
        rough_record "v2_rough${mm}" "$DATA/v2_no_nuts.json" "$mm"
    done
}

# rough_row MM NAME ARGS...: train_row's budget on the rough recipe of spacing MM.
rough_row() {
    local mm=$1 name=$2
    shift 2
    mkdir -p "$ROUGH_OUT"
    step "fig1c_rough${mm}_$name" "$TG" train-ffpm --data "$DATA/v2_rough${mm}" \
        --extra-train "$DATA/v2_rough${mm}_extra" --out "$ROUGH_OUT/${name}_${mm}mm.onnx" --epochs 40 \
        --seed 0 --threads 1 --max-minutes 15 --quiet --cnn-width 0.5 "$@"
}

rough_cnn() {
    for mm in "${ROUGH_MM[@]}"; do
        rough_row "$mm" cnn --arch cnn --frames 1 &
    done
    wait
}

rough_ffpm() {
    rough_row "${ROUGH_MM[0]}" ffpm_t4 --arch ffpm --frames 4 &
    rough_control &
    wait
}

# The control: the first spacing's recipe on tactip-v1 (the default sensor: one 30 ms skin lag,
# no Prony branches, creep or drift) and its single-frame CNN, so the check tells what the
# speed does with and without the skin's memory.
rough_control() {
    local mm=${ROUGH_MM[0]}
    v1_no_nuts
    rough_record "v1_rough${mm}" "$DATA/v1_no_nuts.json" "$mm"
    mkdir -p "$ROUGH_OUT"
    step "fig1c_v1_rough${mm}_cnn" "$TG" train-ffpm --data "$DATA/v1_rough${mm}" \
        --extra-train "$DATA/v1_rough${mm}_extra" --out "$ROUGH_OUT/cnn_v1_${mm}mm.onnx" --epochs 40 \
        --seed 0 --threads 1 --max-minutes 15 --quiet --cnn-width 0.5 --arch cnn --frames 1
}

# A variant of tactip-v2 whose Prony branches relax at 0.1 / 0.5 / 2 s instead of 0.05 / 0.2 / 2 s
# (the same shares; docs/skin_memory.md cites 0.1-10 s for published gel fits, which v2's 50 ms
# branch is below), on the first spacing's rough recipe, with its CNN and FFPM side by side:
# whether slower visible memory is what the 150 mm/s target needs.
slow_branches='{"tactip": {"skin_memory": {"branches":
    [{"share": 0.3, "time_s": 0.1}, {"share": 0.15, "time_s": 0.5}, {"share": 0.03, "time_s": 2.0}]}}}'

rough_slow() {
    local mm=${ROUGH_MM[0]}
    v2_config "$DATA/v2slow_no_nuts.json" "$no_nuts" "$slow_branches"
    rough_record "v2slow_rough${mm}" "$DATA/v2slow_no_nuts.json" "$mm"
    mkdir -p "$ROUGH_OUT"
    local row=(train-ffpm --data "$DATA/v2slow_rough${mm}" --extra-train "$DATA/v2slow_rough${mm}_extra"
        --epochs 40 --seed 0 --threads 1 --max-minutes 15 --quiet --cnn-width 0.5)
    step "fig1c_v2slow_rough${mm}_cnn" "$TG" "${row[@]}" --out "$ROUGH_OUT/cnn_v2slow_${mm}mm.onnx" \
        --arch cnn --frames 1 &
    step "fig1c_v2slow_rough${mm}_ffpm_t4" "$TG" "${row[@]}" --out "$ROUGH_OUT/ffpm_t4_v2slow_${mm}mm.onnx" \
        --arch ffpm --frames 4 &
    wait
    into "$RES/fig1c_v2slow_rough${mm}.json" "$PY" -m tactile_gym.ffpm.fig1c_check \
        --data "$DATA/v2slow_rough${mm}" --model "cnn=$ROUGH_OUT/cnn_v2slow_${mm}mm.onnx" \
        --model "ffpm_t4=$ROUGH_OUT/ffpm_t4_v2slow_${mm}mm.onnx"
}

# tactip-v2 with its fast visible term (`tactip.skin_lag_s`, share 0.52) at ROUGH_LAGS ms instead
# of 30 ms, the rest of v2 kept, on the first spacing's rough recipe: the model-free check
# (ffpm.frame_memory --segment-mm 30 --window-mm 75) found that one dominant first-order lag of
# ~0.1 s costs a single frame most of the force's structure at 150 mm/s while a 4-frame stack
# keeps it (the stack sees the lag's rate, so it can undo it). rough_lag: the recordings and a
# single-frame CNN on each, side by side; rough_lag_ffpm: FFPM (T = 4) on ROUGH_LAG_FFPM beside
# a second CNN seed there (how far the CNN's Fig. 1c numbers move between seeds).
ROUGH_LAGS=(${ROUGH_LAGS:-100 150})
ROUGH_LAG_FFPM=${ROUGH_LAG_FFPM:-${ROUGH_LAGS[0]}}

# lag_config LAG: $DATA/v2lagLAG_no_nuts.json, tactip-v2 without nuts and skin_lag_s LAG ms.
lag_config() {
    local lag_s
    lag_s=$("$PY" -c "print($1 / 1000)")
    v2_config "$DATA/v2lag$1_no_nuts.json" "$no_nuts" "{\"tactip\": {\"skin_lag_s\": $lag_s}}"
}

# lag_row LAG NAME ARGS...: train_row's budget on the LAG ms variant's rough recipe.
lag_row() {
    local lag=$1 name=$2 mm=${ROUGH_MM[0]}
    shift 2
    mkdir -p "$ROUGH_OUT"
    step "fig1c_v2lag${lag}_rough${mm}_$name" "$TG" train-ffpm --data "$DATA/v2lag${lag}_rough${mm}" \
        --extra-train "$DATA/v2lag${lag}_rough${mm}_extra" --out "$ROUGH_OUT/${name}_v2lag${lag}_${mm}mm.onnx" \
        --epochs 40 --seed 0 --threads 1 --max-minutes 15 --quiet --cnn-width 0.5 "$@"
}

# lag_check LAG: fig1c_check on the LAG variant's test split with every model trained on it.
lag_check() {
    local lag=$1 mm=${ROUGH_MM[0]} models=()
    for name in cnn cnn_seed1 ffpm_t4; do
        local f="$ROUGH_OUT/${name}_v2lag${lag}_${mm}mm.onnx"
        [ -f "$f" ] && models+=(--model "$name=$f")
    done
    into "$RES/fig1c_v2lag${lag}_rough${mm}.json" "$PY" -m tactile_gym.ffpm.fig1c_check \
        --data "$DATA/v2lag${lag}_rough${mm}" "${models[@]}"
}

rough_lag() {
    local mm=${ROUGH_MM[0]}
    for lag in "${ROUGH_LAGS[@]}"; do
        lag_config "$lag"
        rough_record "v2lag${lag}_rough${mm}" "$DATA/v2lag${lag}_no_nuts.json" "$mm"
    done
    for lag in "${ROUGH_LAGS[@]}"; do
        lag_row "$lag" cnn --arch cnn --frames 1 &
    done
    wait
    for lag in "${ROUGH_LAGS[@]}"; do
        lag_check "$lag"
    done
}

rough_lag_ffpm() {
    lag_row "$ROUGH_LAG_FFPM" ffpm_t4 --arch ffpm --frames 4 &
    lag_row "$ROUGH_LAG_FFPM" cnn_seed1 --arch cnn --frames 1 --seed 1 &
    wait
    lag_check "$ROUGH_LAG_FFPM"
}

# The model-free check on the rough recipe's design (no nuts, the target every 30 mm of sliding,
# 8 line episodes per speed, 64 px, SSIM also over 75 mm windows) for tactip-v1, v2, the slow
# branches above and each ROUGH_LAGS variant: what pointed rough_lag at one dominant lag.
rough_memory() {
    local run=("$PY" -m tactile_gym.ffpm.frame_memory --episodes 8 --equal-episodes --seed 0
        --segment-mm 30 --window-mm 75 --resolution 64)
    v1_no_nuts
    v2_config "$DATA/v2_no_nuts.json" "$no_nuts"
    v2_config "$DATA/v2slow_no_nuts.json" "$no_nuts" "$slow_branches"
    local names=(v1 v2 v2slow)
    for lag in "${ROUGH_LAGS[@]}"; do
        lag_config "$lag"
        names+=("v2lag${lag}")
    done
    for name in "${names[@]}"; do
        step "fig1c_rough_memory_$name" "${run[@]}" --config "$(cat "$DATA/${name}_no_nuts.json")" \
            --json "$RES/rough_memory_${name}.json"
    done
}

# docs/images/fig1c_rough.png: Fig. 1c's panels (F_z SSIM over 75 mm windows, F_z MAE, per speed)
# from the rough recipe's check JSONs: the v3 (100 ms) CNNs and FFPM, v2's, the v1 control.
rough_plot() {
    local mm=${ROUGH_MM[0]} lag=$ROUGH_LAG_FFPM
    local v3="$RES/fig1c_v2lag${lag}_rough${mm}.json" v2="$RES/fig1c_rough${mm}.json"
    "$PY" -m tactile_gym.ffpm.fig1c_plot --out docs/images/fig1c_rough.png --overwrite \
        --title "Fig. 1c on a rough plate (target every ${mm} mm), 75 mm SSIM windows" \
        --series "tactip-v3 CNN=$v3:cnn" --series "tactip-v3 CNN seed 1=$v3:cnn_seed1" \
        --series "tactip-v3 FFPM=$v3:ffpm_t4" --series "tactip-v2 CNN=$v2:cnn" \
        --series "tactip-v2 FFPM=$v2:ffpm_t4" --series "tactip-v1 CNN=$RES/fig1c_v1_rough${mm}.json:cnn"
}

# Table I on the v3 (ROUGH_LAG_FFPM ms) rough recipe, every row at the equal-budget recipe (15 min,
# one torch thread, two side by side; Mamba-Sea and EfficientViT at their own widths, as
# `baselines` trains them): rough_lag_ffpm's FFPM and CNNs, linked under Table I's names in
# models/fig1c_v3, plus CNN-GRU, CNN-ViT, EfficientViT and Mamba-Sea trained into it, then
# `report equal-budget` on the recipe's test split (docs/results/ffpm_v3_rough.md).
V3_OUT=models/fig1c_v3

# v3_row NAME ARGS...: one Table I row on the v3 rough recipe into $V3_OUT/NAME.onnx.
v3_row() {
    local name=$1 lag=$ROUGH_LAG_FFPM mm=${ROUGH_MM[0]}
    shift
    step "fig1c_v3_rough${mm}_$name" "$TG" train-ffpm --data "$DATA/v2lag${lag}_rough${mm}" \
        --extra-train "$DATA/v2lag${lag}_rough${mm}_extra" --out "$V3_OUT/$name.onnx" --epochs 40 \
        --seed 0 --threads 1 --max-minutes 15 --quiet "$@"
}

v3_table1() {
    local lag=$ROUGH_LAG_FFPM mm=${ROUGH_MM[0]}
    mkdir -p "$V3_OUT"
    for name in ffpm_t4 cnn cnn_seed1; do
        for ext in onnx encoder.onnx head.onnx json; do
            if [ -e "$ROUGH_OUT/${name}_v2lag${lag}_${mm}mm.$ext" ]; then
                ln -sfn "../fig1c_rough/${name}_v2lag${lag}_${mm}mm.$ext" "$V3_OUT/$name.$ext"
            fi
        done
    done
    v3_row cnn_gru --arch cnn-gru --frames 4 --cnn-width 0.5 &
    v3_row cnn_vit --arch cnn-vit --frames 4 --cnn-width 0.5 &
    wait
    v3_row efficientvit --arch efficientvit --frames 1 &
    v3_row mamba_sea --arch mamba-sea --frames 4 &
    wait
    v3_report
}

# The report of v3_table1's models (a step of its own, to rerun it alone).
v3_report() {
    local lag=$ROUGH_LAG_FFPM mm=${ROUGH_MM[0]}
    step fig1c_v3_report "$TG" report equal-budget --models "$V3_OUT" --data "$DATA/v2lag${lag}_rough${mm}" \
        --reference models/ffpm_t4.onnx --out docs/results/ffpm_v3_rough.md --threads 1 --quiet \
        --note "On the tactip-v3 rough recipe (scripts/fig1c_runs.sh rough_lag, v3_table1: tactip-v2 with skin_lag_s ${lag} ms, the rough plate without nuts, PID-VA on a target with knots every ${mm} mm). Every row trained on 1 torch thread beside one other on the other core: FFPM beside CNN seed 1, the CNN beside the 150 ms variant's CNN (rough_lag), CNN-GRU beside CNN-ViT, EfficientViT beside Mamba-Sea (v3_table1)."
}

# EWRC tuned for the v3 FFPM (ffpm.ewrc_tune: alpha and K on the recipe's val split, beta and the
# prediction steps on loop rollouts on tactip-v3) and scored on its test split and in the loop
# (the default nut track, which the model never saw): docs/results/ewrc_tune_v3.md.
v3_ewrc() {
    local lag=$ROUGH_LAG_FFPM mm=${ROUGH_MM[0]}
    step fig1c_v3_ewrc "$TG" ewrc-tune --data "$DATA/v2lag${lag}_rough${mm}" \
        --model "$ROUGH_OUT/ffpm_t4_v2lag${lag}_${mm}mm.onnx" --sensor tactip-v3 --tracks line \
        --episodes 2 --val-episodes 1 --seed 0 --json docs/results/ewrc_tune_v3.json \
        --report docs/results/ewrc_tune_v3.md \
        --note "FFPM trained for 15 min on the tactip-v3 rough recipe (models/fig1c_rough/ffpm_t4_v2lag100_30mm, scripts/fig1c_runs.sh rough_lag_ffpm; its ONNX file is not committed); dataset data/fig1c/v2lag100_rough30 (its val and test splits: the rough plate, no nuts), loop rollouts on tactip-v3 on the default nut track, which the model never saw."
}

rough_check() {
    local mm=${ROUGH_MM[0]}
    if [ -f "$ROUGH_OUT/cnn_v1_${mm}mm.onnx" ]; then
        into "$RES/fig1c_v1_rough${mm}.json" "$PY" -m tactile_gym.ffpm.fig1c_check \
            --data "$DATA/v1_rough${mm}" --model "cnn=$ROUGH_OUT/cnn_v1_${mm}mm.onnx"
    fi
    for mm in "${ROUGH_MM[@]}"; do
        local models=(--model "cnn=$ROUGH_OUT/cnn_${mm}mm.onnx")
        [ -f "$ROUGH_OUT/ffpm_t4_${mm}mm.onnx" ] && models+=(--model "ffpm_t4=$ROUGH_OUT/ffpm_t4_${mm}mm.onnx")
        into "$RES/fig1c_rough${mm}.json" "$PY" -m tactile_gym.ffpm.fig1c_check \
            --data "$DATA/v2_rough${mm}" "${models[@]}"
    done
}

# Every model of this script in `report equal-budget`'s Table I and Fig. 1c, with paired CIs.
report() {
    step fig1c_report "$TG" report equal-budget --models "$OUT" --data "$DATA/v2_pidva" \
        --reference models/ffpm_t4.onnx --out docs/results/ffpm_v2_pidva.md --threads 1 --quiet \
        --note "On PID-VA-only tactip-v2 data (scripts/fig1c_runs.sh: the v2 equal-budget recipe with --drivers legacy). Every row trained on 1 torch thread beside one other training on the other core: FFPM beside the CNN (with a niced pytest file beside both for 9 of their 15 min), FFPM seed 1 beside CNN-GRU, FFPM seed 2 beside CNN-GRU seed 1, CNN-ViT beside EfficientViT, Mamba-Sea beside CNN seed 1 (a niced pytest run of 5 s of CPU beside the CNN-ViT pair). Tables II and III (steps table2 and table3, 2026-12-25, on a 2-core Zen 5 EPYC): T = 1 beside T = 2, T = 8 beside T = 16, no flow extractor beside no attention, and neither with the other core idle but for its first 3 min (a one-worker benchmark of policy cards on the validation split) and 20 s of tests."
}

steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(datasets train check memory rivals baselines table2 table3 report rough_data rough_cnn rough_ffpm rough_check rough_slow
    rough_memory rough_lag rough_lag_ffpm rough_plot v3_table1 v3_ewrc)
for s in "${steps[@]}"; do
    case $s in
        datasets | train | check | memory | rivals | baselines | table2 | table3 | report) "$s" ;;
        rough_data | rough_cnn | rough_ffpm | rough_control | rough_check | rough_slow) "$s" ;;
        rough_memory | rough_lag | rough_lag_ffpm | rough_plot | v3_table1 | v3_report | v3_ewrc) "$s" ;;
        *) echo "unknown step $s" >&2; exit 2 ;;
    esac
done
