#!/usr/bin/env bash
# RLlib PPO against SB3 PPO at the same number of env steps (issue 18's "within 10 %" target):
# the same hyperparams entry (hyperparams/ppo.yml), observation `ft`, the residual action, T env
# steps each (default 100,000) for each seed in SEEDS (default 0), both trained on the
# benchmark's train split (SPLIT, default nut_track_v1:train; SPLIT= trains on train-policy's
# own randomised track instead), then every card and PID-VA on the benchmark's test split
# (EPISODES tracks per band, default 12, no Fig. 8 episodes).
#
#   scripts/rllib_vs_sb3.sh [OUT_DIR]      (T=..., SEEDS="0 1", SPLIT=..., EPISODES=...)
#
# Needs the [train] and [ray] extras.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/rllib_vs_sb3}
T=${T:-100000}
SEEDS=${SEEDS:-0}
SPLIT=${SPLIT-nut_track_v1:train}
EPISODES=${EPISODES:-12}
TG=${TG:-.venv/bin/tactile-gym}
SUITE=()
[ -n "$SPLIT" ] && SUITE=(--suite-split "$SPLIT")
mkdir -p "$OUT"
CARDS=()
for SEED in $SEEDS; do
    "$TG" train-policy --algo ppo --engine sb3 --obs ft --action-mode residual --timesteps "$T" \
        --seed "$SEED" --out "$OUT/sb3_ppo_s$SEED" --no-progress --eval-freq 100000000 \
        --ship last "${SUITE[@]}"
    "$TG" train-policy --algo ppo --engine rllib --obs ft --action-mode residual --timesteps "$T" \
        --seed "$SEED" --out "$OUT/rllib_ppo_s$SEED" --num-env-runners 1 "${SUITE[@]}"
    CARDS+=("$OUT/sb3_ppo_s$SEED.json" "$OUT/rllib_ppo_s$SEED.json")
done
LIST=$(IFS=,; echo "${CARDS[*]}")
"$TG" benchmark --controllers "$LIST,pid-va" --obs ft --episodes "$EPISODES" --fig8-episodes 0 \
    --out "$OUT/bench"
