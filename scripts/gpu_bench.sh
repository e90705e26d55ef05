#!/usr/bin/env bash
# The GPU benchmark in one command (from the repository root of an installed environment on a GPU host):
# scripts/bench_gpu.py, then raw MJX hopper stepping with XLA's default and
# with while/conditional command buffers. Everything is written straight into OUT, so a call cut
# short still brings back the rows measured so far.
#   scripts/gpu_bench.sh "$OUT" [SECONDS for bench_gpu.py]
set -uo pipefail
out=${1:?usage: scripts/gpu_bench.sh OUT_DIR [SECONDS]}
budget=${2:-400}
export PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$PWD/.gpu_work/jax_cache
nvidia-smi --query-gpu=name,memory.total --format=csv > "$out/gpu.txt"
python3 -m pip list 2>/dev/null | grep -i -E "^(jax|jaxlib|brax|mujoco|mujoco-mjx|optax) " >> "$out/gpu.txt"
raw="import sys; sys.path.insert(0, 'scripts'); import bench_mjx; from vrmpo import envs
env = envs.make('hopper')
print('256 envs: (env steps/s, compile s) =', bench_mjx.raw_steps_per_second(env, 256, 300), flush=True)"
timeout "$budget" python3 scripts/bench_gpu.py --out "$out/bench" > "$out/bench.log" 2>&1
timeout 60 python3 -c "$raw" > "$out/raw_default.log" 2>&1
XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL timeout 60 python3 -c "$raw" > "$out/raw_cmdbuf.log" 2>&1
