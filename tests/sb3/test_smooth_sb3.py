"""SmoothPPO / SmoothSAC: SB3 bit for bit at coefficient 0, the penalty's gradient, logging, save/load."""

from __future__ import annotations

import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.logger import KVWriter, Logger

from smoothpolicy.sb3 import SmoothPPO, SmoothSAC, carry_penalty, ppo_actor, sac_actor
from smoothpolicy.smoothness import SmoothnessRegularizer

PPO_KW = dict(n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
SAC_KW = dict(learning_starts=50, batch_size=32, seed=0, device="cpu", policy_kwargs=dict(net_arch=[32, 32]))


class _Capture(KVWriter):
    def __init__(self) -> None:
        self.records: list[dict] = []

    def write(self, key_values, key_excluded, step=0) -> None:
        self.records.append(dict(key_values))

    def close(self) -> None:
        pass


def _same(a, b) -> bool:
    sa, sb = a.policy.state_dict(), b.policy.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def test_carry_penalty_adds_the_penalty_gradient_and_keeps_values():
    w = torch.randn(3, dtype=torch.float64, requires_grad=True)
    x = torch.randn(5, 3, dtype=torch.float64)
    carrier, penalty = x @ w, (w**3).sum()
    out = carry_penalty(carrier, penalty)
    assert torch.equal(out, carrier)
    (g1,) = torch.autograd.grad((out.exp()).mean(), w)
    carrier, penalty = x @ w, (w**3).sum()
    (g2,) = torch.autograd.grad((carrier.exp()).mean() + penalty, w)
    torch.testing.assert_close(g1, g2, rtol=0, atol=1e-14)


def test_smooth_ppo_at_coefficient_zero_is_sb3_ppo_bit_for_bit():
    ref = PPO("MlpPolicy", "CartPole-v1", **PPO_KW).learn(256)
    zero = SmoothPPO("MlpPolicy", "CartPole-v1", smoothness=SmoothnessRegularizer("ar"), smoothness_coef=0.0,
                     temporal_coef=0.0, spectral_norm=False, **PPO_KW).learn(256)  # fmt: skip
    assert _same(ref, zero)
    on = SmoothPPO("MlpPolicy", "CartPole-v1", smoothness=SmoothnessRegularizer("lcp"), smoothness_coef=1.0,
                   **PPO_KW).learn(256)  # fmt: skip
    assert not _same(ref, on)


def test_smooth_sac_at_coefficient_zero_is_sb3_sac_bit_for_bit():
    ref = SAC("MlpPolicy", "Pendulum-v1", **SAC_KW).learn(150)
    zero = SmoothSAC(
        "MlpPolicy", "Pendulum-v1", smoothness=SmoothnessRegularizer("sar"), spectral_norm=False, **SAC_KW
    ).learn(150)
    assert _same(ref, zero)
    on = SmoothSAC("MlpPolicy", "Pendulum-v1", temporal_coef=1.0, **SAC_KW).learn(150)
    assert not _same(ref, on)


def test_the_actor_output_is_sb3s_deterministic_action_and_its_penalty_reaches_only_the_actor():
    ppo = PPO("MlpPolicy", "Pendulum-v1", **PPO_KW)
    obs = torch.randn(8, 3)
    torch.testing.assert_close(ppo_actor(ppo.policy)(obs), ppo.policy.get_distribution(obs).distribution.mean)
    SmoothnessRegularizer("lcp")(ppo_actor(ppo.policy), obs).backward()
    grads = {n: p.grad for n, p in ppo.policy.named_parameters()}
    assert all(g is None for n, g in grads.items() if "value" in n)
    assert (
        grads["action_net.weight"].abs().sum() > 0
        and grads["mlp_extractor.policy_net.0.weight"].abs().sum() > 0
    )
    sac = SAC("MlpPolicy", "Pendulum-v1", **SAC_KW)
    torch.testing.assert_close(sac_actor(sac.actor)(obs), sac.actor(obs, deterministic=True))
    SmoothnessRegularizer("caps-spatial")(
        sac_actor(sac.actor), obs, torch.Generator().manual_seed(0)
    ).backward()
    assert all(p.grad is None for p in sac.critic.parameters())
    assert sac.actor.mu.weight.grad.abs().sum() > 0


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_penalty_is_positive_and_logged(algo):
    cap = _Capture()
    if algo == "ppo":
        model = SmoothPPO("MlpPolicy", "Pendulum-v1", smoothness=SmoothnessRegularizer("gaussian", eps=0.1),
                          smoothness_coef=0.5, temporal_coef=0.5, **PPO_KW)  # fmt: skip
        model.set_logger(Logger(None, [cap]))
        model.learn(128, log_interval=1)
    else:
        model = SmoothSAC("MlpPolicy", "Pendulum-v1", smoothness=SmoothnessRegularizer("caps-temporal"),
                          smoothness_coef=0.5, **SAC_KW)  # fmt: skip
        model.set_logger(Logger(None, [cap]))
        model.learn(220, log_interval=1)
    logged = [r for r in cap.records if "train/smoothness" in r]
    assert logged and all(r["train/smoothness"] > 0 for r in logged)
    r = logged[-1]
    expect = 0.5 * r["train/smoothness_reg"] + 0.5 * r["train/smoothness_temporal"]
    assert r["train/smoothness"] == pytest.approx(expect, rel=1e-6)


@pytest.mark.parametrize("cls", [SmoothPPO, SmoothSAC])
def test_save_load_round_trip_through_sb3(cls, tmp_path):
    kw = PPO_KW if cls is SmoothPPO else SAC_KW
    reg = SmoothnessRegularizer("caps-spatial", spatial_std=0.1)
    model = cls("MlpPolicy", "Pendulum-v1", smoothness=reg, smoothness_coef=0.3, temporal_coef=0.2, **kw)
    model.learn(128)
    model.save(tmp_path / "m.zip")
    back = cls.load(tmp_path / "m.zip", env=model.get_env())
    assert _same(model, back)
    assert (back.smoothness.kind, back.smoothness.spatial_std) == ("caps-spatial", 0.1)
    assert (back.smoothness_coef, back.temporal_coef) == (0.3, 0.2)
    obs = model.get_env().reset()
    assert (model.predict(obs, deterministic=True)[0] == back.predict(obs, deterministic=True)[0]).all()
    back.learn(64)  # training continues after loading


SN_TOL = 5e-3  # σ_max(W/σ̂) - 1 after the power iterations of a short run (measured: PPO 4e-4, SAC 1e-7)


def _sigma(layer: torch.nn.Linear) -> float:
    return float(torch.linalg.matrix_norm(layer.weight.detach(), ord=2))


@pytest.mark.parametrize("cls", [SmoothPPO, SmoothSAC])
def test_spectral_norm_bounds_every_actor_layer_and_leaves_the_rest(cls, tmp_path):
    from torch.nn.utils import parametrize

    kw, steps = (PPO_KW, 256) if cls is SmoothPPO else (SAC_KW, 150)
    model = cls("MlpPolicy", "Pendulum-v1", spectral_norm=True, smoothness=SmoothnessRegularizer("lcp"),
                smoothness_coef=0.1, **kw)  # fmt: skip
    layers = model.actor_linears()
    assert len(layers) == 3  # SB3's default net_arch: two hidden layers and the action head
    raw = [
        float(torch.linalg.matrix_norm(m.parametrizations.weight.original.detach(), ord=2)) for m in layers
    ]
    assert max(abs(r - 1) for r in raw) > 0.3  # SB3's initial weights are far from norm 1
    critic = model.policy.value_net if cls is SmoothPPO else model.critic
    critic_before = {k: v.clone() for k, v in critic.state_dict().items()}
    model.learn(steps)
    model.policy.set_training_mode(False)
    sigmas = [_sigma(m) for m in layers]
    assert all(1 - 1e-5 <= s <= 1 + SN_TOL for s in sigmas), sigmas
    normalized = [m for m in model.policy.modules() if parametrize.is_parametrized(m)]
    assert {id(m) for m in normalized} == {id(m) for m in layers}  # the critic (and log_std) untouched
    after = critic.state_dict()
    assert after.keys() == critic_before.keys()  # plain weights, no parametrization keys
    assert any(not torch.equal(after[k], critic_before[k]) for k in after)  # and still trained by SB3
    model.save(tmp_path / "m.zip")
    back = cls.load(tmp_path / "m.zip", env=model.get_env())
    assert back.spectral_norm and all(parametrize.is_parametrized(m, "weight") for m in back.actor_linears())
    assert _same(model, back)  # the raw weights and the power iteration's u, v
    back.policy.set_training_mode(False)
    assert [_sigma(m) for m in back.actor_linears()] == sigmas
    obs = torch.randn(16, 3).numpy()
    assert (model.predict(obs, deterministic=True)[0] == back.predict(obs, deterministic=True)[0]).all()


def test_bad_arguments():
    with pytest.raises(ValueError, match="smoothness_coef"):
        SmoothPPO("MlpPolicy", "CartPole-v1", smoothness_coef=-1.0, **PPO_KW)
    with pytest.raises(ValueError, match="smoothness must be"):
        SmoothSAC("MlpPolicy", "Pendulum-v1", smoothness="lcp", **SAC_KW)
    with pytest.raises(ValueError, match="spectral_norm"):
        SmoothPPO("MlpPolicy", "CartPole-v1", spectral_norm="yes", **PPO_KW)
