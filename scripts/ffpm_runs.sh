#!/usr/bin/env bash
# Every FFPM command behind docs/results/ffpm.md, in the order they were run.
#
#   scripts/ffpm_runs.sh [STEP ...]     STEP: datasets headline baselines table2 table3 ewrc report (default: these)
#                                       or table2_1epoch (the superseded first Table II attempt, run
#                                       after baselines; not a default step)
#
# Sized for a shared 2-core CPU machine with no GPU (one training at a time, torch on 1 thread;
# the headline on 2). Wall times as run: datasets 38 s + 33 s + 33 s (the extra sets); headline
# 80 min + 91 min (its two cycles; + 46 min for ffpm_t4_base and 30 min for ffpm_t4_w1);
# baselines 22 min + 25 min (cnn_extra) + 26 min (cnn_ft and efficientvit, side by side);
# table2_1epoch 10.5 min (superseded); table2 20 min; table3 11 min; report a few minutes. The runs before 2026-12-16 16:40 UTC logged theirs to data/logs/walltimes.tsv. Each command's output goes to data/logs/NAME.log and its wall time to
# data/logs/walltimes.tsv. `python -m tactile_gym.ffpm.record ...` is the same command as
# `tactile-gym dataset ...`, and `python -m tactile_gym.ffpm.report ffpm ...` as `tactile-gym
# report ffpm ...` (the modules' own entry points, usable before the CLI mounts them).
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PY:-.venv/bin/python}
TG=${TG:-.venv/bin/tactile-gym}
LOGS=data/logs
mkdir -p "$LOGS" models/baselines models/table2 models/table3

# shellcheck source=scripts/step.sh
source scripts/step.sh

datasets() {
    # 64x64: line + circle, 4 speeds, 4 episodes per trajectory at 20 mm/s and proportionally
    # more at faster speeds (128 episodes, ~24.8k frames; train split ~11.4k T=4 windows).
    step dataset_sim64 "$PY" -m tactile_gym.ffpm.record --out data/ffpm_sim64 --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 4 --seed 0 --frames-per-second 50 --resolution 64 --quiet
    # Extra training data for the headline (and the CNN it is compared with): 192 more episodes
    # (37.2k frames) with their own master seed, all in the train split; val and test stay
    # ffpm_sim64's, so every Table I row is scored on the same test episodes.
    step dataset_sim64_extra "$PY" -m tactile_gym.ffpm.record --out data/ffpm_sim64_extra --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 6 --seed 1 --frames-per-second 50 --resolution 64 \
        --val-frac 0 --test-frac 0 --quiet
    # A second extra set (the same recipe, master seed 2) for the headline's second training cycle.
    step dataset_sim64_extra2 "$PY" -m tactile_gym.ffpm.record --out data/ffpm_sim64_extra2 --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 6 --seed 2 --frames-per-second 50 --resolution 64 \
        --val-frac 0 --test-frac 0 --quiet
    # The same episodes (same seeds, plates and force profiles) rendered at 32x32, for Tables II-III.
    step dataset_sim32 "$PY" -m tactile_gym.ffpm.record --out data/ffpm_sim32 --trajectory line,circle \
        --speed-mm-s 20,50,100,150 --episodes 4 --seed 0 --frames-per-second 50 --resolution 32 --quiet
}

headline() {
    # The shipped FFPM, T = 4, 64x64, MobileNetV3-Small at width 0.5, in two cosine cycles.
    # Cycle 1: ffpm_sim64's train split plus ffpm_sim64_extra (4.2x the frames), torch on 2
    # threads, 78 min cap (16 epochs, ~5 min each): trained into runs/ffpm_extra/, shipped as
    # models/ffpm_t4 until cycle 2, now the Table I row baselines/ffpm_t4_extra.
    step ffpm_t4_extra "$TG" train-ffpm --data data/ffpm_sim64 --extra-train data/ffpm_sim64_extra \
        --out models/baselines/ffpm_t4_extra.onnx --frames 4 --epochs 40 --seed 0 --threads 2 --max-minutes 78 \
        --cnn-width 0.5 --quiet
    # Cycle 2: continued from cycle 1's checkpoint (--init-from) with ffpm_sim64_extra2 added, a
    # fresh cosine from lr 3e-4, 88 min cap on 2 threads. Trained into runs/ffpm_ft/ from
    # models/ffpm_t4.pt (cycle 1's checkpoint, then at that path) and copied to models/ffpm_t4.*
    # (the .pt too, for scripts/ffpm_bench.py and export-ffpm), then re-exported by export-ffpm
    # (the exporter gained the onnx_layout rewrite while it trained; the weights are unchanged).
    step ffpm_t4 "$TG" train-ffpm --data data/ffpm_sim64 --extra-train data/ffpm_sim64_extra \
        --extra-train data/ffpm_sim64_extra2 --init-from models/baselines/ffpm_t4_extra.pt --out models/ffpm_t4.onnx \
        --frames 4 --epochs 12 --seed 0 --threads 2 --max-minutes 88 --cnn-width 0.5 --lr 3e-4 --quiet
    # The previous headline, the same model on ffpm_sim64's train split alone (20 of 24 epochs in
    # the 44 min cap, 1 thread), kept as a Table I row: it was trained into runs/ffpm_long/ and
    # shipped as models/ffpm_t4 until the run above replaced it.
    step ffpm_t4_base "$TG" train-ffpm --data data/ffpm_sim64 --out models/baselines/ffpm_t4_base.onnx --frames 4 \
        --epochs 24 --seed 0 --threads 1 --max-minutes 44 --cnn-width 0.5 --quiet
    # The first headline, at the paper's width 1.0 (8 of 9 epochs, ~196 s each, in the 30 min
    # cap), kept as a Table I row: it was trained as models/ffpm_t4.onnx and moved here.
    step ffpm_t4_w1 "$TG" train-ffpm --data data/ffpm_sim64 --out models/baselines/ffpm_t4_w1.onnx --frames 4 \
        --epochs 9 --seed 0 --threads 1 --max-minutes 30 --quiet
}

baselines() {
    # Table I / Fig. 1c baselines on the same 64x64 data. The single-frame CNN gets the same 9
    # epochs as FFPM (it is ~4x cheaper per window); CNN-GRU and CNN-ViT are capped at 6 min
    # (about 1.5 epochs: the schedule follows wall time and still ends at the low rate).
    step cnn "$TG" train-ffpm --data data/ffpm_sim64 --out models/baselines/cnn.onnx --arch cnn --frames 1 \
        --epochs 9 --seed 0 --threads 1 --max-minutes 8 --quiet
    # The single-frame CNN on the headline's training data (Fig. 1c compares the two), 25 min cap.
    step cnn_extra "$TG" train-ffpm --data data/ffpm_sim64 --extra-train data/ffpm_sim64_extra \
        --out models/baselines/cnn_extra.onnx --arch cnn --frames 1 --epochs 9 --seed 0 --threads 1 --max-minutes 25 --quiet
    # The CNN continued like the headline (--init-from cnn_extra, + ffpm_sim64_extra2, lr 3e-4),
    # so Fig. 1c compares models that saw the same data; and EfficientViT-M0 on the same three
    # train splits from scratch. These two ran side by side, one thread each, 25 min caps.
    step cnn_ft "$TG" train-ffpm --data data/ffpm_sim64 --extra-train data/ffpm_sim64_extra \
        --extra-train data/ffpm_sim64_extra2 --init-from models/baselines/cnn_extra.pt --out models/baselines/cnn_ft.onnx \
        --arch cnn --frames 1 --epochs 12 --seed 0 --threads 1 --max-minutes 25 --lr 3e-4 --quiet
    step efficientvit "$TG" train-ffpm --data data/ffpm_sim64 --extra-train data/ffpm_sim64_extra \
        --extra-train data/ffpm_sim64_extra2 --out models/baselines/efficientvit.onnx --arch efficientvit --frames 1 \
        --epochs 9 --seed 0 --threads 1 --max-minutes 25 --quiet
    step cnn_gru "$TG" train-ffpm --data data/ffpm_sim64 --out models/baselines/cnn_gru.onnx --arch cnn-gru \
        --frames 4 --epochs 2 --seed 0 --threads 1 --max-minutes 6 --quiet
    step cnn_vit "$TG" train-ffpm --data data/ffpm_sim64 --out models/baselines/cnn_vit.onnx --arch cnn-vit \
        --frames 4 --epochs 2 --seed 0 --threads 1 --max-minutes 6 --quiet
}

table2_1epoch() {
    # First attempt at Table II, superseded (not in the default steps): 1 epoch at batch 32 is
    # ~357 steps, too few -- every T ended at the untrained plateau (test MAE ~1.3 N). T = 16 was
    # stopped after ~1 min and Table III's 1-epoch runs were never started. The records are kept
    # in models/attempts/table2_1epoch/ (ONNX files deleted) and listed by the report.
    for t in 1 2 4 8 16; do
        step "t2_frames$t" "$TG" train-ffpm --data data/ffpm_sim32 --out "models/table2/ffpm_t$t.onnx" \
            --frames "$t" --epochs 1 --seed 0 --threads 1 --max-minutes 4 --quiet
    done
    mkdir -p models/attempts/table2_1epoch
    mv models/table2/*.json models/attempts/table2_1epoch/
    rm -f models/table2/*
}

table2() {
    # Table II at a reduced budget: 32x32 frames, batch 8 (4x the optimiser steps of batch 32 for
    # the same compute: ~1000 steps in the 3 min cap), 3 min of training each, all T alike.
    # --epochs 3 is never reached; the cosine schedule follows the wall-clock cap. (T = 4 ran first,
    # as a pilot, without --quiet.)
    step t2b_frames4 "$TG" train-ffpm --data data/ffpm_sim32 --out models/table2/ffpm_t4.onnx --frames 4 \
        --epochs 3 --batch-size 8 --seed 0 --threads 1 --max-minutes 3
    for t in 1 2 8 16; do
        step "t2b_frames$t" "$TG" train-ffpm --data data/ffpm_sim32 --out "models/table2/ffpm_t$t.onnx" \
            --frames "$t" --epochs 3 --batch-size 8 --seed 0 --threads 1 --max-minutes 3 --quiet
    done
}

table3() {
    # Table III (extractor x attention) at the Table II budget, T = 4; the run with both is
    # Table II's T = 4 run (models/table2/ffpm_t4).
    step t3_no_extractor "$TG" train-ffpm --data data/ffpm_sim32 --out models/table3/ffpm_no_extractor.onnx \
        --frames 4 --epochs 3 --batch-size 8 --seed 0 --threads 1 --max-minutes 3 --no-extractor --quiet
    step t3_no_attention "$TG" train-ffpm --data data/ffpm_sim32 --out models/table3/ffpm_no_attention.onnx \
        --frames 4 --epochs 3 --batch-size 8 --seed 0 --threads 1 --max-minutes 3 --no-attention --quiet
    step t3_neither "$TG" train-ffpm --data data/ffpm_sim32 --out models/table3/ffpm_neither.onnx \
        --frames 4 --epochs 3 --batch-size 8 --seed 0 --threads 1 --max-minutes 3 --no-extractor --no-attention --quiet
}

ewrc() {
    # EWRC on the nominal sensor (docs/results/ewrc.md, ~14 min), then on other sensor units
    # whose skin is 15 % softer ... 15 % stiffer (docs/results/ewrc_shift.md; records its own
    # datasets into data/ewrc_shift/, ~9 min). Both before `report`, which embeds their JSON.
    step ewrc "$TG" ewrc-eval --data data/ffpm_sim64 --model models/ffpm_t4.onnx --out docs/results/ewrc.md
    step ewrc_shift "$TG" ewrc-shift --model models/ffpm_t4.onnx --out docs/results/ewrc_shift.md
}

report() {
    step report "$PY" -m tactile_gym.ffpm.report ffpm --models models --data data/ffpm_sim64 \
        --table2-data data/ffpm_sim32 --out docs/results/ffpm.md --threads 1
}

steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(datasets headline baselines table2 table3 ewrc report)
for s in "${steps[@]}"; do
    case $s in
        datasets | headline | baselines | table2_1epoch | table2 | table3 | ewrc | report) "$s" ;;
        *) echo "unknown step $s" >&2; exit 2 ;;
    esac
done
