app_name: vrmpo-train
header: |
  vrmpo-train: mirror policy optimization (MPO) and variance-reduced MPO (VRMPO),
  "Policy Optimization with Stochastic Mirror Descent". One call trains the whole
  seeds x sweep.p x sweep.lr grid in one compiled JAX program and writes
  <run dir>/metrics.csv (one row per seed, p, lr and iteration).
footer: |
  Examples:
    vrmpo-train                                   # Short Corridor, VRMPO, 8 seeds
    vrmpo-train algo=mpo algo.mirror.p=1.5 num_seeds=16
    vrmpo-train algo=reinforce sweep.lr=[0.001,0.003,0.01]
    vrmpo-train -m algo=mpo,vrmpo algo.mirror.p=1.5,2,3 seed=0,8   # seeds 0-7 and 8-15
    vrmpo-train hydra.run.dir=runs/demo
    vrmpo-train env=cartpole algo=vrmpo          # tuned/cartpole_vrmpo.yaml applies
    vrmpo-train env=hopper algo=vrmpo algo.mirror.p=1.5   # Algorithm 3 on MJX Hopper
    vrmpo-train env=pendulum budget.env_steps=20000 algo.epoch_steps=1000 algo.num_envs=4
    vrmpo-train env=cartpole algo=ppo            # tuned/cartpole_ppo.yaml: solves CartPole in ~20k steps
    vrmpo-train env=hopper algo=td3 num_seeds=4  # a Table 2 baseline on MJX Hopper
    vrmpo-train +experiment=figure2              # Figure 2: 3 envs x 5 lr jobs, 5 seeds x 13 p each
    vrmpo-train -m hydra/launcher=joblib hydra.launcher.n_jobs=2 seed=0,8   # parallel jobs
    vrmpo-train -m seed=0,8,16 hydra.sweep.dir=sweeps/a resume=true  # rerun a killed sweep: skips
                                                 # complete jobs, resumes the rest from checkpoints
    vrmpo-train +experiment=figure2 devices=2    # the grid split across 2 GPUs (default: all visible)
  seed is the first of num_seeds consecutive seeds (seed=8 num_seeds=8: seeds
  8-15); a multirun's jobs must not overlap (seed=0,8, or num_seeds=1 seed=0,1).
  Read many runs back: vrmpo-report RUNS_DIR (tables and figures; vrmpo-report --help).
  Use --hydra-help for Hydra's own flags (launchers, sweepers, output dirs).
template: |
  ${hydra.help.header}
  == Config groups (group=option) ==
  $APP_CONFIG_GROUPS

  tuned/<env>_<algo> is picked automatically: settings that learn on that env.
  experiment/* are presets that reproduce the paper (+experiment=figure2).
  algo.step_size: fixed (the paper) | normalised (NOT in the paper: each step's
  Euclidean length is algo.lr, whatever p and the gradient's scale).

  == Algorithms ==
    vpg        monte_carlo estimator, full return R(tau) on every step (eq. 14)
    reinforce  monte_carlo estimator, reward-to-go (G(PO)MDP)
    mpo        running_mean estimator, Algorithm 1 (eq. 20-23)
    vrmpo      the form follows the env (algo.form=auto; the CSV's form column says which ran):
                 discrete actions: vrmpo_traj; continuous actions: vrmpo_ac
    vrmpo_traj  recursive estimator, Algorithm 2 (eq. 25-26): trajectories, discrete actions
    vrmpo_ac    Algorithm 3 (D.2): off-policy actor-critic, replay memory, two critics, recursive
                l_p mirror steps for the actor; continuous actions (pendulum, MuJoCo on MJX)
  Variance-reduced peers (trajectory form, any mirror map, VRMPO's batches):
    svrpg      SVRPG (Papini et al. 2018, eq. 31): snapshot gradient + importance-weighted correction
    srvr_pg    SRVR-PG (Xu et al. 2020): the recursion with importance weights
    hapg       HAPG (Shen et al. 2019, eq. 32): Hessian-vector-product correction at a random point
    storm_pg   STORM-PG (Yuan et al. 2020): recursive momentum (algo.estimator.beta)
    page_pg    PAGE-PG (Gargiani et al. 2022): big batch with probability algo.estimator.refresh_prob
  Baselines of Table 2 (D.5), in the same loop and CSV schema, 400-300 nets by default:
    td3        TD3 (sfujim/TD3): clipped double Q, target smoothing, delayed actor; continuous actions
    ddpg       DDPG as sfujim/TD3's OurDDPG: one critic, no smoothing, no delay; continuous actions
    ppo        PPO (baselines ppo2): clipped objective, GAE; discrete classic control and continuous
    trpo       TRPO (Spinning Up): conjugate gradients, KL bound, line search; no lr; as ppo's envs

  Trajectory methods spend budget.trajectories; Algorithm 3 and the baselines spend budget.env_steps
  in epochs of algo.epoch_steps, each followed by a deterministic evaluation. MuJoCo envs run on brax's MJX
  backend (env.backend=mjx in conf/env/*.yaml; overridable, recorded in the CSV).

  == Config (override any key: foo.bar=value) ==
  $CONFIG
  ${hydra.help.footer}
