"""How the policies learn: configuration, environments, trainers.

- :mod:`~baselines.training.train_config`: :class:`~baselines.training.train_config.TrainConfig`
  (carries a :class:`~uavthreat_env.config.SimConfig`), the default hyperparameters;
- :mod:`~baselines.training.trainer`: :func:`~baselines.training.trainer.train` with
  stable-baselines3 (checkpoints, resume, periodic evaluation against the reference);
- :mod:`~baselines.training.vec_env`: :class:`~baselines.training.vec_env.UAVVecEnv`, the SB3
  vector env over the batched simulator;
- :mod:`~baselines.training.learners`: the policy class of each ``--policy`` and the imitation
  recipes' entry;
- :mod:`~baselines.training.rllib_engine`: multi-agent PPO on RLlib (needs the ``ray`` extra);
- :mod:`~baselines.training.curves`: the learning-curve figure of a run.
"""
