hydra:
  run:
    dir: results/cartpole_gymnasium/run
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: vrmpo-train
    header: 'vrmpo-train: mirror policy optimization (MPO) and variance-reduced MPO
      (VRMPO),

      "Policy Optimization with Stochastic Mirror Descent". One call trains the whole

      seeds x sweep.p x sweep.lr grid in one compiled JAX program and writes

      <run dir>/metrics.csv (one row per seed, p, lr and iteration).

      '
    footer: "Examples:\n  vrmpo-train                                   # Short Corridor,\
      \ VRMPO, 8 seeds\n  vrmpo-train algo=mpo algo.mirror.p=1.5 num_seeds=16\n  vrmpo-train\
      \ algo=reinforce sweep.lr=[0.001,0.003,0.01]\n  vrmpo-train -m algo=mpo,vrmpo\
      \ algo.mirror.p=1.5,2,3 seed=0,8   # seeds 0-7 and 8-15\n  vrmpo-train hydra.run.dir=runs/demo\n\
      \  vrmpo-train env=cartpole algo=vrmpo          # tuned/cartpole_vrmpo.yaml\
      \ applies\n  vrmpo-train env=hopper algo=vrmpo algo.mirror.p=1.5   # Algorithm\
      \ 3 on MJX Hopper\n  vrmpo-train env=pendulum budget.env_steps=20000 algo.epoch_steps=1000\
      \ algo.num_envs=4\n  vrmpo-train env=cartpole algo=ppo            # tuned/cartpole_ppo.yaml:\
      \ solves CartPole in ~20k steps\n  vrmpo-train env=hopper algo=td3 num_seeds=4\
      \  # a Table 2 baseline on MJX Hopper\n  vrmpo-train +experiment=figure2   \
      \           # Figure 2: 3 envs x 5 lr jobs, 5 seeds x 13 p each\n  vrmpo-train\
      \ -m hydra/launcher=joblib hydra.launcher.n_jobs=2 seed=0,8   # parallel jobs\n\
      \  vrmpo-train -m seed=0,8,16 hydra.sweep.dir=sweeps/a resume=true  # rerun\
      \ a killed sweep: skips\n                                               # complete\
      \ jobs, resumes the rest from checkpoints\n  vrmpo-train +experiment=figure2\
      \ devices=2    # the grid split across 2 GPUs (default: all visible)\nseed is\
      \ the first of num_seeds consecutive seeds (seed=8 num_seeds=8: seeds\n8-15);\
      \ a multirun's jobs must not overlap (seed=0,8, or num_seeds=1 seed=0,1).\n\
      Read many runs back: vrmpo-report RUNS_DIR (tables and figures; vrmpo-report\
      \ --help).\nUse --hydra-help for Hydra's own flags (launchers, sweepers, output\
      \ dirs).\n"
    template: "${hydra.help.header}\n== Config groups (group=option) ==\n$APP_CONFIG_GROUPS\n\
      \ntuned/<env>_<algo> is picked automatically: settings that learn on that env.\n\
      experiment/* are presets that reproduce the paper (+experiment=figure2).\nalgo.step_size:\
      \ fixed (the paper) | normalised (NOT in the paper: each step's\nEuclidean length\
      \ is algo.lr, whatever p and the gradient's scale).\n\n== Algorithms ==\n  vpg\
      \        monte_carlo estimator, full return R(tau) on every step (eq. 14)\n\
      \  reinforce  monte_carlo estimator, reward-to-go (G(PO)MDP)\n  mpo        running_mean\
      \ estimator, Algorithm 1 (eq. 20-23)\n  vrmpo      the form follows the env\
      \ (algo.form=auto; the CSV's form column says which ran):\n               discrete\
      \ actions: vrmpo_traj; continuous actions: vrmpo_ac\n  vrmpo_traj  recursive\
      \ estimator, Algorithm 2 (eq. 25-26): trajectories, discrete actions\n  vrmpo_ac\
      \    Algorithm 3 (D.2): off-policy actor-critic, replay memory, two critics,\
      \ recursive\n              l_p mirror steps for the actor; continuous actions\
      \ (pendulum, MuJoCo on MJX)\nVariance-reduced peers (trajectory form, any mirror\
      \ map, VRMPO's batches):\n  svrpg      SVRPG (Papini et al. 2018, eq. 31): snapshot\
      \ gradient + importance-weighted correction\n  srvr_pg    SRVR-PG (Xu et al.\
      \ 2020): the recursion with importance weights\n  hapg       HAPG (Shen et al.\
      \ 2019, eq. 32): Hessian-vector-product correction at a random point\n  storm_pg\
      \   STORM-PG (Yuan et al. 2020): recursive momentum (algo.estimator.beta)\n\
      \  page_pg    PAGE-PG (Gargiani et al. 2022): big batch with probability algo.estimator.refresh_prob\n\
      Baselines of Table 2 (D.5), in the same loop and CSV schema, 400-300 nets by\
      \ default:\n  td3        TD3 (sfujim/TD3): clipped double Q, target smoothing,\
      \ delayed actor; continuous actions\n  ddpg       DDPG as sfujim/TD3's OurDDPG:\
      \ one critic, no smoothing, no delay; continuous actions\n  ppo        PPO (baselines\
      \ ppo2): clipped objective, GAE; discrete classic control and continuous\n \
      \ trpo       TRPO (Spinning Up): conjugate gradients, KL bound, line search;\
      \ no lr; as ppo's envs\n\nTrajectory methods spend budget.trajectories; Algorithm\
      \ 3 and the baselines spend budget.env_steps\nin epochs of algo.epoch_steps,\
      \ each followed by a deterministic evaluation. MuJoCo envs run on brax's MJX\n\
      backend (env.backend=mjx in conf/env/*.yaml; overridable, recorded in the CSV).\n\
      \n== Config (override any key: foo.bar=value) ==\n$CONFIG\n${hydra.help.footer}\n"
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: RUN
  searchpath: []
  callbacks: {}
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.run.dir=results/cartpole_gymnasium/run
    - hydra.mode=RUN
    task:
    - env=cartpole
  job:
    name: vrmpo-train
    chdir: false
    override_dirname: env=cartpole
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /work/main/results/cartpole_gymnasium/run
    choices:
      algo: vrmpo
      algo/estimator: recursive
      algo/mirror: lp
      env: cartpole
      tuned: cartpole_vrmpo
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: vrmpo
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
