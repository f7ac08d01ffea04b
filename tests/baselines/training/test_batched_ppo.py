"""The batched PPO trainer: SB3 parity of the update, budget, masking, truncation, configs, files."""

from __future__ import annotations

import csv
import json
import pickle

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from baselines.agents import agent_policy, load_agent  # noqa: E402
from baselines.training.batched_ppo import BatchedPPO, gae, make_rollout_env  # noqa: E402
from baselines.training.ppo_config import PPOConfig  # noqa: E402
from baselines.training.ppo_policy import BatchedPPOPolicy, load_run, save_run  # noqa: E402
from baselines.training.ppo_run import train_ppo  # noqa: E402

SMALL = dict(scenario="tiny", n_episodes=32, n_steps=8, batch_size=128, n_epochs=2)


# ------------------------------------------------------------------ parity with SB3 PPO
def _sb3_model(cfg: PPOConfig):
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    from baselines.training.vec_env import UAVVecEnv

    env = UAVVecEnv("tiny", n_episodes=cfg.n_episodes, config=cfg.train_sim(), seed=0)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=cfg.n_steps,
        batch_size=cfg.n_episodes * cfg.n_steps,
        n_epochs=cfg.n_epochs,
        learning_rate=cfg.learning_rate,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef,
        vf_coef=cfg.vf_coef,
        max_grad_norm=cfg.max_grad_norm,
        policy_kwargs={"net_arch": list(cfg.net_arch)},
        device="cpu",
        seed=0,
    )
    model.set_logger(configure(None, []))
    return model


def _copy_weights(sb3_policy, net) -> None:
    """SB3's MlpPolicy -> ActorCritic (the same layers, module doc of ppo_networks)."""
    src = [
        *[m for m in sb3_policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)],
        *[m for m in sb3_policy.mlp_extractor.value_net if isinstance(m, torch.nn.Linear)],
        sb3_policy.action_net,
        sb3_policy.value_net,
    ]
    dst = [
        *[m for m in net.pi_body.modules() if isinstance(m, torch.nn.Linear)],
        *[m for m in net.vf_body.modules() if isinstance(m, torch.nn.Linear)],
        net.pi_head,
        net.vf_head,
    ]
    with torch.no_grad():
        for a, b in zip(src, dst, strict=True):
            b.weight.copy_(a.weight)
            b.bias.copy_(a.bias)


def _sb3_buffer(model, tr: BatchedPPO):
    """Our rollout in SB3's buffer: truncation as SB3 does it (reward + gamma V(final))."""
    b, c = tr.buf, tr.config
    buf = model.rollout_buffer
    buf.reset()
    trunc = b["done"] & ~b["terminated"]
    reward = b["reward"] + c.gamma * torch.where(trunc, b["next_value"], 0.0)
    start = torch.zeros_like(b["done"][0])
    for t in range(c.n_steps):
        buf.add(
            b["obs"][t].numpy(),
            b["action"][t].numpy()[:, None],
            reward[t].numpy(),
            start.numpy(),
            b["value"][t],
            b["logp"][t],
        )
        start = b["done"][t]
    last = b["next_value"][-1].clone()  # V of the next observation (unless the flight ended)
    buf.compute_returns_and_advantage(last, b["done"][-1].numpy())
    return buf


def _shared_start(cfg: PPOConfig):
    """Our trainer after one rollout and an SB3 PPO holding the same weights and data."""
    tr = BatchedPPO(cfg)
    tr.collect()
    model = _sb3_model(cfg)
    _copy_weights(model.policy, tr.model)
    tr.optimizer = torch.optim.Adam(tr.model.parameters(), lr=cfg.learning_rate, eps=1e-5)
    b = tr.buf
    with torch.no_grad():  # the rollout's values and log-probs under the shared weights
        T, N = cfg.n_steps, tr.env.N
        logits, value = tr.model(b["obs"].reshape(T * N, -1))
        b["value"].copy_(value.reshape(T, N))
        lp = torch.log_softmax(logits, -1).gather(1, b["action"].reshape(-1, 1))
        b["logp"].copy_(lp.reshape(T, N))
        # bootstrap values (the truncated states' are kept: both trainers get the same numbers)
        following = torch.cat([b["value"][1:], b["next_value"][-1:]], dim=0)
        trunc = b["done"] & ~b["terminated"]
        b["next_value"].copy_(torch.where(trunc, b["next_value"], following))
    buf = _sb3_buffer(model, tr)
    model._current_progress_remaining = 1.0
    return tr, model, buf


def _weights_gap(tr: BatchedPPO, model) -> float:
    from baselines.training.ppo_networks import make_network

    e = tr.env
    ref = make_network(tr.config, e.obs_shape, e.n_actions, e.state_shape, e.m)
    _copy_weights(model.policy, ref)
    ours = torch.cat([p.detach().reshape(-1) for p in tr.model.parameters()])
    theirs = torch.cat([p.detach().reshape(-1) for p in ref.parameters()])
    return float((ours - theirs).abs().max())


PARITY = {**SMALL, "batch_size": 256, "mask_actions": False, "max_cycles": 6}


@pytest.mark.parametrize("clip_range", [0.2, 0.05])
def test_batched_ppo__update_equals_sb3_ppo(clip_range):
    """One rollout of tiny (with truncations: max_cycles 6) and the same weights: our GAE is
    SB3's buffer's, and two epochs of our update (the second one clips) land on SB3's weights."""
    cfg = PPOConfig(**PARITY, clip_range=clip_range)
    tr, model, buf = _shared_start(cfg)
    assert bool((tr.buf["done"] & ~tr.buf["terminated"]).any())  # some truncations
    adv, ret = tr.advantages()
    np.testing.assert_allclose(buf.advantages, adv.numpy(), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(buf.returns, ret.numpy(), rtol=1e-5, atol=1e-5)
    model.train()
    tr.update()
    assert _weights_gap(tr, model) < 1e-4


@pytest.mark.parametrize(
    "change", [{"clip_range": 0.01}, {"gae_lambda": 0.5}, {"normalize_advantage": False}]
)
def test_batched_ppo__parity_check_fails_on_a_wrong_update(change):
    """The check is sharp: ours with another clip, GAE lambda or no advantage normalisation
    ends far from SB3's weights."""
    cfg = PPOConfig(**{**PARITY, "n_epochs": 4})
    tr, model, _ = _shared_start(cfg)
    model.train()
    tr.config = PPOConfig(**{**PARITY, "n_epochs": 4, **change})
    tr.update()
    assert _weights_gap(tr, model) > 1e-3


# ------------------------------------------------------------------ GAE and truncation
def test_gae__bootstraps_truncation_not_termination():
    g, lam = 0.9, 0.5
    r = torch.tensor([[1.0], [2.0], [3.0]])
    v = torch.tensor([[0.5], [0.25], [1.0]])
    nv = torch.tensor([[0.25], [7.0], [4.0]])  # step 1 truncated: V(final state) = 7
    done = torch.tensor([[False], [True], [True]])
    term = torch.tensor([[False], [False], [True]])
    adv, ret = gae(r, v, nv, done, term, g, lam)
    a2 = 3.0 - 1.0  # terminated: no bootstrap
    a1 = 2.0 + g * 7.0 - 0.25  # truncated: bootstrap, trace cut
    a0 = 1.0 + g * 0.25 - 0.5 + g * lam * a1
    np.testing.assert_allclose(adv.squeeze(1).numpy(), [a0, a1, a2], rtol=1e-6)
    np.testing.assert_allclose(ret.numpy(), (adv + v).numpy())


def test_rollouts__truncated_slots_keep_their_final_observation():
    cfg = PPOConfig(scenario="tiny", max_cycles=3)
    env = make_rollout_env(cfg, n_episodes=8)
    first = env.obs.copy()
    for _t in range(3):
        out = env.step(np.zeros(8, dtype=np.int64))  # east, into the threats or along row 0
    trunc = out.truncated_slots
    assert len(trunc) > 0 and bool(out.truncated[trunc].all())
    # the final observation is the UAV's after its 3 moves, the env's the fresh episode's
    assert not np.allclose(out.final_obs, first[trunc])
    np.testing.assert_allclose(env.obs[trunc], first[trunc])


def test_batched_ppo__truncation_bootstraps_from_the_final_state():
    cfg = PPOConfig(**SMALL, max_cycles=3)
    tr = BatchedPPO(cfg)
    tr.collect()
    b = tr.buf
    trunc = b["done"] & ~b["terminated"]
    assert bool(trunc.any())
    # at a truncation next_value is not the next step's value (a fresh episode's)
    t, n = (int(i) for i in trunc.nonzero()[0])
    if t + 1 < cfg.n_steps:
        assert float(b["next_value"][t, n]) != float(b["value"][t + 1, n])


# ------------------------------------------------------------------ budget, masking, teams
@pytest.mark.parametrize("n_uavs", [1, 2])
def test_batched_ppo__agent_steps_are_the_budget_within_one_rollout(n_uavs):
    team = {"n_uavs": n_uavs, "reward": "at_least_k"} if n_uavs > 1 else {}
    cfg = PPOConfig(**SMALL, **team, timesteps=1500)
    tr = BatchedPPO(cfg)
    counted = []
    tr.learn(cfg.timesteps, lambda t: counted.append(int(t.buf["flying"].sum())))
    assert cfg.timesteps <= tr.agent_steps < cfg.timesteps + cfg.rollout_slots
    assert tr.agent_steps == sum(counted)  # flying UAV-steps only
    if n_uavs > 1:
        assert tr.agent_steps < tr.slot_steps  # finished UAVs' slots were not counted


def test_batched_ppo__a_masked_action_is_never_sampled():
    cfg = PPOConfig(**SMALL, ent_coef=0.0)
    tr = BatchedPPO(cfg)
    with torch.no_grad():  # push the untrained policy toward moves off the map (north-west)
        tr.model.pi_head.bias.copy_(torch.tensor([0, 0, 0, 0, 5.0, 5.0, 5.0, 0]))
    for _ in range(3):
        tr.collect()
        b = tr.buf
        legal = b["mask"].gather(2, b["action"][..., None]).squeeze(2)
        assert bool(legal[b["flying"]].all())
    assert bool((~b["mask"]).any())  # there were masked moves to avoid
    pol = BatchedPPOPolicy(tr.model, cfg, deterministic=False, seed=0)
    obs = {"observation": b["obs"][0, 0].numpy(), "action_mask": b["mask"][0, 0].numpy()}
    picks = {pol.predict(obs)[0] for _ in range(200)}
    assert all(bool(b["mask"][0, 0, a]) for a in picks)


def test_batched_ppo__finished_uavs_do_not_enter_the_loss():
    cfg = PPOConfig(**SMALL, n_uavs=3, reward="at_least_k", k=1, algo="mappo")
    tr = BatchedPPO(cfg)
    tr.collect()
    b = tr.buf
    assert not bool(b["flying"].all())  # some UAVs finished before their team
    assert float(b["reward"][~b["flying"]].abs().sum()) == 0.0
    assert tr.update()  # the centralised critic trains on the flying steps


# ------------------------------------------------------------------ configs
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"n_steps": 0}, "n_steps"),
        ({"batch_size": 2.5}, "batch_size"),
        ({"learning_rate": -1.0}, "learning_rate"),
        ({"gamma": "x"}, "gamma='x'"),
        ({"gamma": None}, "gamma=None"),
        ({"algo": "a2c"}, "algo"),
        ({"policy": "cnn"}, "policy"),
        ({"net_arch": [64, 0]}, "net_arch"),
        ({"temperature": 0.0}, "temperature"),
        ({"loss_impl": "jax"}, "loss_impl"),
        ({"mask_actions": 1}, "mask_actions"),
        ({"train_seeds": (0, 10), "eval_seeds": (5, 20)}, "overlap"),
    ],
)
def test_ppo_config__bad_input_is_a_value_error_naming_it(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PPOConfig(**kwargs)


def test_ppo_config__critic_resolves_by_algo_and_mappo_keeps_its_own():
    assert PPOConfig().critic == "local" and not PPOConfig().centralised
    assert PPOConfig(algo="mappo", n_uavs=2, reward="at_least_k").critic == "state"
    assert PPOConfig(critic="state").centralised  # PPO with a critic on the global state
    old = PPOConfig().to_dict()
    del old["critic"]  # a config.json written before the field: its run's critic
    assert PPOConfig.from_dict(old).critic == "local"
    with pytest.raises(ValueError, match="critic='local' with algo='mappo'.*algo='ippo'"):
        PPOConfig(algo="mappo", n_uavs=2, reward="at_least_k", critic="local")
    with pytest.raises(ValueError, match="critic"):
        PPOConfig(critic="global")


def test_ppo_config__json_round_trip_and_refusals():
    cfg = PPOConfig(algo="mappo", n_uavs=2, reward="at_least_k", net_arch=(32,), seed=3)
    data = json.loads(json.dumps(cfg.to_dict()))
    assert PPOConfig.from_dict(data) == cfg
    with pytest.raises(ValueError, match="format"):
        PPOConfig.from_dict({**data, "format": "other"})
    with pytest.raises(ValueError, match="n_epochs"):
        PPOConfig.from_dict({**data, "n_epochs": "4"})
    with pytest.raises(ValueError, match="unknown"):
        PPOConfig.from_dict({**data, "momentum": 0.9})


def test_ppo_config__the_discount_given_is_the_one_learned_with():
    """``gamma`` is both a PPOConfig field and a SimConfig option: the run's field takes it
    (it used to be routed to ``sim`` and lost), the shaping discounts by it, and a ``sim`` whose
    discount differs from the learner's is refused rather than overwritten."""
    cfg = PPOConfig(scenario="tiny", gamma=0.999)
    assert cfg.gamma == 0.999 and cfg.train_sim().gamma == 0.999
    assert PPOConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))).gamma == 0.999
    assert make_rollout_env(PPOConfig(**SMALL, gamma=0.9)).config.gamma == 0.9  # the shaping's
    sim = PPOConfig(scenario="tiny").sim.replace(gamma=0.9)
    with pytest.raises(ValueError, match=r"sim gamma=0.9 is not the learner's discount gamma"):
        PPOConfig(scenario="tiny", sim=sim)


# ------------------------------------------------------------------ files and logs
@pytest.mark.parametrize("algo, critic", [("ppo", "auto"), ("mappo", "auto"), ("ppo", "state")])
def test_save_load__round_trip_rebuilds_the_network(tmp_path, algo, critic):
    team = {"n_uavs": 2, "reward": "at_least_k"} if algo == "mappo" else {}
    cfg = PPOConfig(**SMALL, **team, algo=algo, critic=critic, timesteps=300)
    tr = BatchedPPO(cfg).learn(cfg.timesteps)
    # the critic reads the global state for MAPPO and for critic="state" (one UAV here)
    assert hasattr(tr.model, "state_body") == (algo == "mappo" or critic == "state")
    save_run(tmp_path, cfg, tr.model)
    model, loaded = load_run(tmp_path)
    assert loaded == cfg
    for k, v in tr.model.state_dict().items():
        assert torch.equal(model.state_dict()[k], v)
    model2, cfg2 = load_agent(tmp_path / "model.pt")
    obs = tr.env.obs[: cfg.sim.n_uavs]
    agents = {
        f"uav_{i}": {"observation": obs[i], "action_mask": tr.env.mask[i]} for i in range(len(obs))
    }
    a1, _ = agent_policy(model2, cfg2).predict(agents)
    a2, _ = tr.policy().predict(agents)
    assert a1 == a2


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_save_load__refuses_anything_but_tensors(tmp_path):
    cfg = PPOConfig(**SMALL)
    save_run(tmp_path, cfg, BatchedPPO(cfg).model)
    (tmp_path / "model.pt").write_bytes(pickle.dumps({"x": object()}))
    with pytest.raises(ValueError, match="cannot load the weights .* is not a torch state_dict"):
        load_run(tmp_path)
    (tmp_path / "model.pt").write_bytes(b"junk")  # had said only "... model.pt': 174812789"
    with pytest.raises(ValueError, match=r"not a torch state_dict saved by a batched-PPO run \("):
        load_run(tmp_path)
    save_run(tmp_path, cfg, BatchedPPO(cfg).model)
    (tmp_path / "config.json").write_text(json.dumps({"format": "uavthreat-ppo-config"}))
    with pytest.raises(ValueError, match="version"):
        load_run(tmp_path)


def test_train_ppo__writes_tensorboard_and_csv_logs(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cfg = PPOConfig(**SMALL, timesteps=600, eval_every=300, eval_episodes=5)
    res = train_ppo(cfg, tmp_path / "run", log_dir=tmp_path / "logs")
    run = res.log_dir
    assert run is not None and run.parent == tmp_path / "logs"
    rows = list(csv.DictReader((run / "train.csv").open()))
    assert len(rows) == res.trainer.updates and int(rows[-1]["agent_steps"]) == res.agent_steps
    assert {"policy_loss", "value_loss", "entropy", "approx_kl", "eval_success"} <= set(rows[0])
    acc = EventAccumulator(str(run))
    acc.Reload()
    assert "value_loss" in acc.Tags()["scalars"]
    assert len(acc.Scalars("entropy")) == res.trainer.updates
    assert (tmp_path / "run" / "model.pt").is_file() and (
        tmp_path / "run" / "progress.csv"
    ).is_file()
    again = train_ppo(cfg, None, log_dir=tmp_path / "logs", evaluate=False)
    assert again.log_dir.name.endswith("-2")  # one directory per run


@pytest.mark.parametrize("algo", ["ppo", "mappo"])
def test_batched_ppo__torchrl_loss_and_gae_make_the_same_update(algo):
    pytest.importorskip("torchrl")
    team = {"n_uavs": 2, "reward": "at_least_k"} if algo == "mappo" else {}
    nets = []
    for impl in ("native", "torchrl"):
        tr = BatchedPPO(PPOConfig(**SMALL, **team, algo=algo, loss_impl=impl))
        tr.collect()
        if nets:
            adv, _ = tr.advantages()
            np.testing.assert_allclose(adv.numpy(), nets[0][1].numpy(), rtol=1e-5, atol=1e-6)
        nets.append((tr, tr.advantages()[0]))
        tr.update()
    a, b = (torch.cat([p.detach().reshape(-1) for p in t.model.parameters()]) for t, _ in nets)
    assert float((a - b).abs().max()) < 1e-4


# ------------------------------------------------------------------ networks and random maps
def test_grid_cnn__patches_a_30x30_map_and_keeps_small_maps_whole():
    from baselines.training.ppo_networks import GridCNN

    big = GridCNN((5, 30, 30), 64)
    assert big.conv[0].stride == (5, 5) and big(torch.zeros(3, 5, 30, 30)).shape == (3, 64)
    small = GridCNN((5, 5, 7), 32)
    assert small.conv[0].stride == (1, 1) and small(torch.zeros(2, 5, 5, 7)).shape == (2, 32)
    odd = GridCNN((4, 13, 17), 16)  # rows and cols not multiples of the patch: zero-padded
    assert odd(torch.zeros(1, 4, 13, 17)).shape == (1, 16)


@pytest.mark.parametrize("algo", ["ppo", "mappo"])
def test_batched_ppo__cnn_on_the_grid_observation_trains_and_reloads(tmp_path, algo):
    team = {"n_uavs": 2, "reward": "at_least_k"} if algo == "mappo" else {}
    cfg = PPOConfig(**SMALL, **team, algo=algo, observation="grid", timesteps=200)
    assert cfg.policy == "cnn"
    tr = BatchedPPO(cfg).learn(cfg.timesteps)
    assert tr.stats["value_loss"] >= 0
    save_run(tmp_path, cfg, tr.model)
    model, _ = load_run(tmp_path)
    obs = torch.from_numpy(tr.env.obs[:4])
    assert torch.equal(model.logits(obs), tr.model.logits(obs))


def test_rollouts__random_map_groups_drain_then_move_to_a_fresh_map():
    cfg = PPOConfig(
        scenario="random-areas",
        scenario_kwargs={"rows": 6, "cols": 6},
        train_seeds=(0, 1000),
        eval_seeds=(5000, 5010),
        episodes_per_map=4,
        map_steps=3,
    )
    env = make_rollout_env(cfg, n_episodes=8)
    maps0 = [g.sim.scenario for g in env.groups]
    assert len(env.groups) == 2 and maps0[0] is not maps0[1]
    held_seen = False
    for _ in range(60):
        env.step(np.random.default_rng(0).integers(0, 8, size=8))
        for g in env.groups:
            if g.held is not None and g.held.any():
                held_seen = True
                slots = np.flatnonzero(np.repeat(g.held, env.m)) + g.b0 * env.m
                assert not env.flying[slots].any()  # waiting episodes fly no steps
    assert held_seen
    assert all(g.sim.scenario is not m for g, m in zip(env.groups, maps0, strict=True))


def test_rollouts__a_group_that_waits_too_long_cuts_its_flights_short():
    cfg = PPOConfig(
        scenario="random-areas",
        scenario_kwargs={"rows": 6, "cols": 6},
        train_seeds=(0, 1000),
        eval_seeds=(5000, 5010),
        episodes_per_map=4,
        map_steps=2,
    )
    env = make_rollout_env(cfg, n_episodes=4)
    assert env.max_cycles == 36
    first = env.groups[0].sim
    cut = []
    for t in range(4):  # loiter: east, west, east, ... never arrives
        out = env.step(np.full(4, 0 if t % 2 else 4, dtype=np.int64))
        cut.append(len(out.truncated_slots))
    assert cut[:3] == [0, 0, 0] and cut[3] > 0  # cut at 2 map_steps, long before max_cycles
    assert env.groups[0].sim is not first and env.flying.all()
