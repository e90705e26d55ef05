#!/usr/bin/env bash
# The GPU readiness check of Algorithm 3 in one command: raw MJX hopper stepping against the vrmpo-train
# program at the same batch, then the CLI command itself.
# Run from the repository root of an installed environment on a GPU host:
#   scripts/gpu_smoke.sh "$OUT"     -> bench_mjx.{md,json}, bench.log, gpu.txt, hopper.log (+ hopper_metrics.csv)
set -uo pipefail
out=${1:?usage: scripts/gpu_smoke.sh OUT_DIR}
nvidia-smi --query-gpu=name,memory.total --format=csv > "$out/gpu.txt"
python3 -m pip list 2>/dev/null | grep -i -E "^(jax|jaxlib|brax|mujoco|optax|gymnax|hydra|flax|numpy|pandas) " >> "$out/gpu.txt"
python3 scripts/bench_mjx.py --env hopper --num-envs 1 64 --iterations 200 --out "$out" > "$out/bench.log" 2>&1
python3 -m vrmpo.cli env=hopper algo=vrmpo budget.env_steps=20000 num_seeds=2 hydra.run.dir=/tmp/hopper \
  > "$out/hopper.log" 2>&1
cp /tmp/hopper/metrics.csv "$out/hopper_metrics.csv"
