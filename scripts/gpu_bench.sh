#!/usr/bin/env bash
# Issue 6's GPU benchmark as one device command (run from the repository root after installing .whl, see
# ../shared/device/README.md): raw MJX hopper stepping with XLA's default and with while/conditional
# command buffers, then scripts/bench_gpu.py. Work goes to .gpu_work/ (kept between calls on a warm
# machine, so a second call resumes the bench), and is copied to OUT at the end.
#   scripts/gpu_bench.sh "$OUT" [SECONDS for bench_gpu.py]
set -uo pipefail
out=${1:?usage: scripts/gpu_bench.sh OUT_DIR [SECONDS]}
budget=${2:-400}
work=.gpu_work
mkdir -p "$work/bench"
export PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$PWD/$work/jax_cache
nvidia-smi --query-gpu=name,memory.total --format=csv > "$out/gpu.txt"
python3 -m pip list 2>/dev/null | grep -i -E "^(jax|jaxlib|brax|mujoco|mujoco-mjx|optax) " >> "$out/gpu.txt"
raw="import sys; sys.path.insert(0, 'scripts'); import bench_mjx; from vrmpo import envs
env = envs.make('hopper')
for e in (256,):
    print(e, 'envs: (env steps/s, compile s) =', bench_mjx.raw_steps_per_second(env, e, 300), flush=True)"
if [ ! -f "$work/raw_default.log" ]; then
  timeout 60 python3 -c "$raw" > "$work/raw_default.log" 2>&1
  XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL timeout 60 python3 -c "$raw" \
    > "$work/raw_cmdbuf.log" 2>&1
fi
timeout "$budget" python3 scripts/bench_gpu.py --out "$work/bench" >> "$work/bench.log" 2>&1
cp "$work"/raw_*.log "$work/bench.log" "$work"/bench/bench.* "$out/"
