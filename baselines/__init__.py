"""baselines: policies and experiments on the environment (reference policy, RL agents, CLI)."""
