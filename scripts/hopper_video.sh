#!/usr/bin/env bash
# A trained Hopper on video, rendered on the CPU: PPO on Gymnasium's Hopper-v5 (3 seeds x 200,000 env
# steps: the CPU Table 2's PPO cell, results/table2_cpu), its saved policies played again by vrmpo-eval
# (the run's last evaluation, repeated), and the best member's best episode drawn by MuJoCo's renderer.
#   scripts/hopper_video.sh [OUT] [OVERRIDE...]   (default results/hopper_video; ~8 min on 2 CPU cores)
# Each OVERRIDE (Hydra, e.g. budget.env_steps=2000) is appended to the vrmpo-train call.
# Run from the repository root in an environment with vrmpo installed. A run already complete in OUT/run
# is kept, so a second call only renders again.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results/hopper_video}
extra=("${@:2}")
start=$SECONDS
[ -f "$out/run/run.json" ] || vrmpo-train env=hopper env.backend=gymnasium algo=ppo budget.env_steps=200000 \
  num_seeds=3 hydra.run.dir="$out/run" "${extra[@]}"
vrmpo-eval "$out/run" --video "$out/hopper.gif"
echo "hopper_video.sh: $((SECONDS - start)) s"
