#!/usr/bin/env bash
# The sharding benchmark on a host with one or more GPUs, in one command (from the repository root of an
# installed environment): scripts/bench_shard.py, one Figure 2 job
# (65 runs) on 1, 2, 4, ... of the GPUs, each count timed in this one call. NVLink multicast stays off
# (NCCL_NVLS_ENABLE=0): the grid's runs never communicate, but NCCL must not touch it either way.
#   scripts/shard_gpu.sh OUT [TRAJECTORIES] [REPEATS]
# The runs' own dirs stay in .gpu_work/shard; OUT gets gpu.txt, the log and bench_shard.{csv,md}.
set -uo pipefail
out=${1:?usage: scripts/shard_gpu.sh OUT [TRAJECTORIES] [REPEATS]}
trajectories=${2:-200}
repeats=${3:-2}
work=.gpu_work/shard
rm -rf "$work" && mkdir -p "$work"
export PYTHONUNBUFFERED=1 NCCL_NVLS_ENABLE=0 TORCH_SYMM_MEM_DISABLE_MULTICAST=1 NVSHMEM_DISABLE_NVLS=1
nvidia-smi --query-gpu=name,memory.total --format=csv > "$out/gpu.txt"
python3 -m pip list 2>/dev/null | grep -i -E "^(jax|jaxlib|jax-cuda[0-9]*-plugin|brax|optax|orbax-checkpoint) " >> "$out/gpu.txt"
python3 scripts/bench_shard.py --out "$work" --trajectories "$trajectories" --repeats "$repeats" \
  > "$out/bench_shard.log" 2>&1
status=$?
cp "$work"/bench_shard.csv "$work"/bench_shard.md "$out"/ 2>/dev/null
exit $status
