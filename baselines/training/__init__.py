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
- :mod:`~baselines.training.curves`: the learning-curve figure of a run;
- :mod:`~baselines.training.model_io`: models saved and loaded as weights only, with the records
  that check them; :mod:`~baselines.training.sim_options`: the simulation options of a run and
  :class:`~baselines.training.sim_options.RunConfig`, the fields and checks that ``TrainConfig``
  and ``PPOConfig`` share;
- the batched PPO, IPPO and MAPPO trainer (``--engine batched``):
  :mod:`~baselines.training.ppo_config` (its hyperparameters), :mod:`~baselines.training.rollouts`
  (B parallel episodes stepped in-process on the batched simulator),
  :mod:`~baselines.training.ppo_networks` and :mod:`~baselines.training.ppo_policy` (the batched
  torch policies and critics), :mod:`~baselines.training.torchrl_loss` (TorchRL's PPO loss and
  GAE), :mod:`~baselines.training.batched_ppo` (the update loop) and
  :mod:`~baselines.training.ppo_run` (a run: logs, checkpoints, the saved model).
"""
