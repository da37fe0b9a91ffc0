#!/usr/bin/env bash
# The runs behind the shipped policy cards and docs/results/benchmark_v1.md, in order
# (2-core AMD EPYC; seed 0 each; the first two about 15 min per 600k steps). scripts/ship_card.py
# copies a run's card and actor into python/tactile_gym/models/policies/ under its shipped name.
set -euo pipefail
TG=${TG:-.venv/bin/tactile-gym}
RESIDUAL='{"task": {"safety_penalty": 200.0, "residual_velocity_m_s": 0.1}}'
for obs in oracle ft; do  # -> ppo-residual-fs4-oracle, ppo-residual-fs4-ft
  $TG train-baseline --obs "$obs" --action-mode residual --frame-stack 4 --timesteps 600000 \
    --checkpoints 6 --config "$RESIDUAL" --out "runs/baselines/ppo-residual-$obs-fs4"
done
# ffpm_ewrc: planned 1.2M steps, stopped after the 1.0M checkpoint for session time; the
# 800k checkpoint was selected on validation -> ppo-residual-fs4-ffpm_ewrc.
timeout 2h $TG train-baseline --obs ffpm_ewrc --action-mode residual --frame-stack 4 \
  --timesteps 1200000 --checkpoints 6 --config "$RESIDUAL" \
  --out runs/baselines/ppo-residual-ffpm_ewrc-fs4-long || true
# If it was stopped: python scripts/select_checkpoints.py runs/baselines/.ppo-residual-ffpm_ewrc-fs4-long.run-* \
#   --out runs/baselines/ppo-residual-ffpm_ewrc-fs4-long --obs ffpm_ewrc --timesteps 1200000 --config "$RESIDUAL"
# Since 2026-12-18 train-baseline steps the native vector env on the train split (the lines
# above, run today, need --vector-env python to retrain the cards shipped from them).
# ffpm_ewrc again, 2M steps natively -> ppo-residual-fs4-ffpm_ewrc-v2:
timeout 80m $TG train-baseline --obs ffpm_ewrc --action-mode residual --frame-stack 4 \
  --timesteps 2000000 --checkpoints 8 --config "$RESIDUAL" --jobs 2 \
  --out runs/baselines/ppo-residual-ffpm_ewrc-fs4-native
.venv/bin/python scripts/ship_card.py runs/baselines/ppo-residual-ffpm_ewrc-fs4-native \
  ppo-residual-fs4-ffpm_ewrc-v2
# The end-to-end tactile policy (a CNN on the frames beside the state) -> ppo-residual-image:
timeout 50m $TG train-baseline --obs image --action-mode residual --timesteps 400000 \
  --checkpoints 5 --config "$RESIDUAL" --hyperparams '{"n_epochs": 5}' --jobs 2 \
  --out runs/baselines/ppo-residual-image
.venv/bin/python scripts/ship_card.py runs/baselines/ppo-residual-image ppo-residual-image
# The frame-stacked baselines of this stop: ALGO-MODE-fs4-OBS, trained on the train split and
# shipped under that name. Velocity mode: the action is the normal velocity itself (no PID-VA).
VELOCITY='{"task": {"safety_penalty": 200.0}}'
train_and_ship() {  # algo action-mode config timesteps obs...
  local algo=$1 mode=$2 config=$3 steps=$4; shift 4
  for obs in "$@"; do
    timeout 30m $TG train-baseline --algo "$algo" --obs "$obs" --action-mode "$mode" \
      --frame-stack 4 --timesteps "$steps" --checkpoints 5 --config "$config" --jobs 1 \
      --out "runs/baselines/$algo-$mode-$obs-fs4"
    .venv/bin/python scripts/ship_card.py "runs/baselines/$algo-$mode-$obs-fs4" "$algo-$mode-fs4-$obs"
  done
}
train_and_ship sac residual "$RESIDUAL" 300000 oracle ft ffpm_ewrc
train_and_ship sac velocity "$VELOCITY" 300000 oracle ffpm_ewrc ft
train_and_ship ppo velocity "$VELOCITY" 600000 oracle ffpm_ewrc ft
# SAC residual on ffpm_ewrc again at 4x the budget, with 4 and with 16 stacked observations (16 =
# 80 ms at 200 Hz: four camera frames of the estimate, the F/T delay), side by side on the 2-core
# Zen 5 (2026-12-25); both against the shipped ffpm_ewrc cards per speed band on the validation
# split (selection only; runs/val/val_sac_long.md), then the fs16 run shipped (its validation
# score 0.935 N against the shipped SAC card's 1.169; the PPO card's 0.814 stays the best):
for fs in 4 16; do
  timeout 80m $TG train-baseline --algo sac --obs ffpm_ewrc --action-mode residual \
    --frame-stack "$fs" --timesteps 1200000 --checkpoints 6 --config "$RESIDUAL" --jobs 1 \
    --out "runs/baselines/sac-residual-ffpm_ewrc-fs$fs-long" &
done
wait
$TG benchmark --split validation --obs ffpm_ewrc --episodes 24 --fig8-episodes 0 --jobs 1 \
  --controllers pid-va,ppo-residual-fs4-ffpm_ewrc-v2,sac-residual-fs4-ffpm_ewrc,runs/baselines/sac-residual-ffpm_ewrc-fs16-long.json,runs/baselines/sac-residual-ffpm_ewrc-fs4-long.json \
  --out runs/val --name val_sac_long --no-progress
.venv/bin/python scripts/ship_card.py runs/baselines/sac-residual-ffpm_ewrc-fs16-long \
  sac-residual-fs16-ffpm_ewrc
# Training draws and shaping (2026-12-25, Zen 5, seed 0; validation per band in
# runs/val/val_bandsteps.md and val_s4.md, selection only). A band's episodes last in inverse
# proportion to its speed, so drawn equally often the 15 % band gets 8 % of the env steps;
# --band-weights 2:5:10:15 gives each band about a quarter. PPO with those weights (1.2M):
# validation 1.019 N, worse than the PPO card in every band (not shipped); PPO with the
# squared-overshoot term instead (--overshoot-penalty 0.5, 1.2M): 0.944 N (not shipped); SAC fs16
# with the weights (1.2M, side by side with the PPO runs): 0.835 N, the best of all at 10 and 15 %
# and worse than PID-VA at 2 % -> sac-residual-fs16-ffpm_ewrc-bandsteps.
STEPS='{"2": 2, "5": 5, "10": 10, "15": 15}'
timeout 70m $TG train-baseline --obs ffpm_ewrc --action-mode residual --frame-stack 4 \
  --timesteps 1200000 --checkpoints 6 --config "$RESIDUAL" --band-weights "$STEPS" --jobs 1 \
  --out runs/baselines/ppo-residual-ffpm_ewrc-fs4-bandsteps &
timeout 70m $TG train-baseline --algo sac --obs ffpm_ewrc --action-mode residual --frame-stack 16 \
  --timesteps 1200000 --checkpoints 6 --config "$RESIDUAL" --band-weights "$STEPS" --jobs 1 \
  --out runs/baselines/sac-residual-ffpm_ewrc-fs16-bandsteps &
wait
timeout 70m $TG train-baseline --obs ffpm_ewrc --action-mode residual --frame-stack 4 \
  --timesteps 1200000 --checkpoints 6 --config "$RESIDUAL" --overshoot-penalty 0.5 --jobs 1 \
  --out runs/baselines/ppo-residual-ffpm_ewrc-fs4-os05
$TG benchmark --split validation --obs ffpm_ewrc --episodes 24 --fig8-episodes 0 --jobs 1 \
  --controllers pid-va,ppo-residual-fs4-ffpm_ewrc-v2,sac-residual-fs16-ffpm_ewrc,runs/baselines/sac-residual-ffpm_ewrc-fs16-bandsteps.json,runs/baselines/ppo-residual-ffpm_ewrc-fs4-os05.json \
  --out runs/val --name val_s4 --no-progress
.venv/bin/python scripts/ship_card.py runs/baselines/sac-residual-ffpm_ewrc-fs16-bandsteps \
  sac-residual-fs16-ffpm_ewrc-bandsteps
# The image card brings its own obs mode (PID-VA runs on it too, for the paired differences).
$TG benchmark --controllers all --obs oracle,ft,ffpm_ewrc --out docs/results --name benchmark_v1
