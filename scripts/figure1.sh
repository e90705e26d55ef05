#!/usr/bin/env bash
# Figure 1: Short Corridor, start-state value against trajectories for VPG, REINFORCE, MPO and VRMPO.
# Two starts: the paper's theta_0 ~ U[-0.5,0.5]^2 (mean v ~ -12.4) and a hard start, p_right = 0.05 (v ~ -82).
# Each (start, algo) is ONE vrmpo-train call: 16 seeds x its lr grid, vmapped in one compiled program.
# The report picks each method's lr by the area under its mean curve, then plots and tabulates it.
# Usage: scripts/figure1.sh [RUNS_DIR] [OUT_DIR] [OVERRIDE...]     (about 6 minutes on a 2-core CPU)
# Each OVERRIDE (Hydra, e.g. num_seeds=2 budget.trajectories=64) is appended to every vrmpo-train call,
# so it wins over the script's own settings; give RUNS_DIR and OUT_DIR to pass any.
set -euo pipefail
runs=${1:-results/figure1/runs}
out=${2:-results/figure1}
extra=("${@:3}")
common=(num_seeds=16 budget.trajectories=2000)
declare -A grid=(
  [vpg]="[0.00003,0.0001,0.0003]"
  [reinforce]="[0.0001,0.0003,0.001,0.003]"
  [mpo]="[0.0001,0.0003,0.001,0.003]"
  [vrmpo]="[0.0001,0.0003,0.001,0.003]"
)
for start in paper hard; do
  init=()
  [[ $start == hard ]] && init=("env.policy.init_theta=[-1.4722,1.4722]")
  for algo in vpg reinforce mpo vrmpo; do
    vrmpo-train algo=$algo "sweep.lr=${grid[$algo]}" "${common[@]}" "${init[@]}" \
      "hydra.run.dir=$runs/$start/$algo" "${extra[@]}"
  done
done
python "$(dirname "$0")/figure1_report.py" "$runs" "$out"
