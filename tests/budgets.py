"""The smallest budgets that still run every part of each algo family: overrides for tests that train."""

TINY = ("env.horizon=20", "budget.env_steps=60", "algo.epoch_steps=20", "algo.num_envs=2", "algo.eval_episodes=1",
        "num_seeds=2", "checkpoint.chunks=3", "checkpoint.every=1")
OFF_POLICY = ("algo.start_steps=10", "algo.minibatch=8", "algo.memory=100")
ALGOS = {
    "vrmpo": (*OFF_POLICY, "algo.inner_steps=1"),
    "td3": OFF_POLICY,
    "ddpg": OFF_POLICY,
    "ppo": ("algo.rollout_steps=5", "algo.update.minibatches=2", "algo.update.epochs=1", "algo.value_minibatches=2",
            "algo.value_epochs=1"),
    "trpo": ("algo.rollout_steps=5", "algo.value_epochs=1", "algo.update.cg_iters=2", "algo.update.backtrack_iters=2"),
}
