#!/usr/bin/env bash
# The runs behind the shipped policy cards and docs/results/benchmark_v1.md, in order
# (2-core AMD EPYC, about 15 min per 600k-step run; seed 0 each). Copy a card and its .onnx into
# python/tactile_gym/models/policies/ under its shipped name to ship it.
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
$TG benchmark --controllers all --obs oracle,ft,ffpm_ewrc --out docs/results --name benchmark_v1
