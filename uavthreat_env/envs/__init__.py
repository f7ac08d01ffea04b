"""The environments: thin adapters over :class:`~uavthreat_env.sim.BatchSim`.

- :mod:`~uavthreat_env.envs.pettingzoo_env`: the PettingZoo ParallelEnv and AEC env
  (``uavthreat_env.parallel_env``, ``uavthreat_env.envs.pettingzoo_env``);
- :mod:`~uavthreat_env.envs.gym_env`: the single-UAV Gymnasium env and the batched vector env;
- :mod:`~uavthreat_env.envs.torchrl_env`: the native TorchRL env (needs the ``torchrl`` extra);
- :mod:`~uavthreat_env.envs.adapter`: what the adapters share (option and action checks,
  the set-up of the simulator and its observation builder, the info dicts of one episode's
  UAVs, rendering of one episode);
- :mod:`~uavthreat_env.envs.registration`: the environment ids; :mod:`~uavthreat_env.envs.render`:
  RGB and ANSI frames and the human window.

Nothing is imported here, so ``import uavthreat_env`` stays light: import the module you need.
"""
