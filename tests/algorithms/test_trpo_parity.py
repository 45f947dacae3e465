"""One TRPO update against sb3-contrib's ``TRPO.train()`` on the same rollout (issue 17, item 1).

sb3-contrib collects a rollout (2 copies × 256 steps) on InvertedPendulum-v5 (terminations), Pendulum-v1
(its 200-step time limit, bootstrapped) or Hopper-v5 (3 actions); its policy and value parameters are
copied into our networks; the update then runs in float64 on both sides: sb3-contrib's ``train()`` and
our GAE, advantage standardization, :func:`trpo_step` and :func:`fit_value` on the same batch with the
sb3-contrib-matching options (``kl_over_actions="mean"``, ``line_search_kl="new_old"``, the conjugate
gradient started from sb3-contrib's 1e-4 · N(0, I) draw, Adam ε = 1e-5, the same minibatch orders). GAE,
λ-returns and the critic agree to 1e-10, the policy step to 1e-4 of its length (the 10 conjugate-gradient
iterations amplify round-off), the KL and the surrogate to 1e-4. The second test shows the one design
difference that changes the step size: sb3-contrib bounds the KL averaged over the action dimensions.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smoothpolicy.algorithms.trpo import fit_value, flat_params, gae, trpo_step
from smoothpolicy.policies import MLP, GaussianMLP

pytest.importorskip("sb3_contrib")

N_STEPS, N_ENVS, MINIBATCH, CRITIC_EPOCHS = 256, 2, 64, 3
GAMMA, LAM, MAX_KL, DAMPING, CG_ITERS = 0.99, 0.97, 0.01, 0.01, 10


def _sb3_model(env_id: str, seed: int):
    from sb3_contrib import TRPO
    from stable_baselines3.common.env_util import make_vec_env

    return TRPO(
        "MlpPolicy",
        make_vec_env(env_id, n_envs=N_ENVS, seed=seed),
        learning_rate=1e-3,
        n_steps=N_STEPS,
        batch_size=MINIBATCH,
        gamma=GAMMA,
        gae_lambda=LAM,
        cg_max_steps=CG_ITERS,
        cg_damping=DAMPING,
        line_search_shrinking_factor=0.8,
        line_search_max_iter=10,
        n_critic_updates=CRITIC_EPOCHS,
        target_kl=MAX_KL,
        policy_kwargs=dict(
            net_arch=dict(pi=[16, 16], vf=[16, 16]),
            activation_fn=torch.nn.Tanh,
            log_std_init=-0.5,
            ortho_init=False,
        ),
        seed=seed,
        device="cpu",
    )


def _collect(model) -> None:
    """One rollout into ``model.rollout_buffer`` (as ``learn`` does before its first ``train``)."""
    _, callback = model._setup_learn(N_STEPS * N_ENVS, None)
    callback.on_training_start(locals(), globals())
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=N_STEPS)


def _copy_linear(dst: torch.nn.Linear, src: torch.nn.Linear) -> None:
    with torch.no_grad():
        dst.weight.copy_(src.weight)
        dst.bias.copy_(src.bias)


def _our_networks(model) -> tuple[GaussianMLP, MLP]:
    """Our policy and value networks holding sb3's parameters (policy: log_std, pi MLP, action_net)."""
    pol = model.policy
    obs_dim, act_dim = pol.observation_space.shape[0], pol.action_space.shape[0]
    net = GaussianMLP(obs_dim, act_dim, (16, 16), "tanh")
    value = MLP(obs_dim, 1, (16, 16), "tanh")
    sb3_pi = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)] + [pol.action_net]
    sb3_vf = [m for m in pol.mlp_extractor.value_net if isinstance(m, torch.nn.Linear)] + [pol.value_net]
    for dst, src in zip([m for m in net.mean_net.modules() if isinstance(m, torch.nn.Linear)], sb3_pi):
        _copy_linear(dst, src)
    for dst, src in zip([m for m in value.modules() if isinstance(m, torch.nn.Linear)], sb3_vf):
        _copy_linear(dst, src)
    with torch.no_grad():
        net.log_std.copy_(pol.log_std)
    return net, value


def _sb3_actor_flat(model) -> torch.Tensor:
    """sb3's actor parameters in its own order (log_std, pi MLP, action_net) = our GaussianMLP's order."""
    return torch.cat([p.detach().reshape(-1) for n, p in model.policy.named_parameters() if "value" not in n])


def _sb3_value_flat(model) -> torch.Tensor:
    pol = model.policy
    return torch.cat(
        [
            p.detach().reshape(-1)
            for p in [*pol.mlp_extractor.value_net.parameters(), *pol.value_net.parameters()]
        ]
    )


def _env_major(a: np.ndarray) -> np.ndarray:
    """``(T, E, ...) -> (E*T, ...)`` environment by environment (SB3's ``swap_and_flatten``, our batches)."""
    return np.swapaxes(a, 0, 1).reshape(a.shape[0] * a.shape[1], *a.shape[2:])


def _to_float64(model) -> np.ndarray:
    """Continue in float64 from the collected rollout: sb3's policy, the buffer's arrays, the
    log-probabilities of the actions and the GAE recomputed by sb3's own buffer (so that both
    implementations are compared far below float32 round-off); returns V(last observation) ``(E,)``."""
    buf = model.rollout_buffer
    model.policy.double()
    for name in ("observations", "actions", "rewards", "values", "episode_starts"):
        setattr(buf, name, getattr(buf, name).astype(np.float64))
    with torch.no_grad():
        dist = model.policy.get_distribution(torch.as_tensor(buf.observations.reshape(N_STEPS * N_ENVS, -1)))
        logp = dist.log_prob(torch.as_tensor(buf.actions.reshape(N_STEPS * N_ENVS, -1)))
        buf.log_probs = logp.numpy().reshape(N_STEPS, N_ENVS)
        last_values = model.policy.predict_values(torch.as_tensor(model._last_obs, dtype=torch.float64))
    buf.values = buf.values.astype(np.float64)
    buf.advantages, buf.returns = np.zeros_like(buf.values), np.zeros_like(buf.values)
    buf.compute_returns_and_advantage(last_values=last_values, dones=model._last_episode_starts)
    return last_values.numpy().ravel()


def _one_update(env_id: str, seed: int, monkeypatch: pytest.MonkeyPatch, **ours) -> dict:
    """Run sb3-contrib's ``train()`` and ours on one rollout; the quantities to compare.

    After collecting (in float32), SB3's networks take observations in their dtype through ``monkeypatch``
    (SB3 casts Box observations to float32), so that the update runs in float64.
    ``ours``: :func:`trpo_step` options (default: the sb3-contrib-matching ones); ``use_cg_init`` (default
    true) starts our conjugate gradient from sb3-contrib's draw times ``cg_init_scale`` (default 1)."""
    opts = {"max_kl": MAX_KL, "damping": DAMPING, "line_search_kl": "new_old", "kl_over_actions": "mean"}
    opts.update(ours)
    use_cg_init, cg_init_scale = opts.pop("use_cg_init", True), opts.pop("cg_init_scale", 1.0)
    import stable_baselines3.common.policies as sb3_policies

    monkeypatch.undo()
    torch.manual_seed(seed)
    model = _sb3_model(env_id, seed)
    _collect(model)
    monkeypatch.setattr(sb3_policies, "preprocess_obs", lambda obs, space, normalize_images=True: obs)
    last_values = _to_float64(model)
    buf = model.rollout_buffer
    # The batch, before sb3's ``get`` flattens it in place (T, E, ...).
    obs = torch.as_tensor(_env_major(buf.observations.copy()))
    act = torch.as_tensor(_env_major(buf.actions.copy()))
    reward, values = buf.rewards.copy(), buf.values.copy()
    starts, sb3_adv = buf.episode_starts.copy(), _env_major(buf.advantages.copy())
    sb3_returns = _env_major(buf.returns.copy())
    last_dones = model._last_episode_starts.astype(bool)
    net, value = _our_networks(model)
    net, value = net.double(), value.double()
    assert torch.equal(flat_params(net), _sb3_actor_flat(model))
    theta0, value0 = flat_params(net), flat_params(value)

    # sb3's update, with the random draws it makes recorded: the CG start (torch) and the minibatch
    # orders (numpy: one permutation for the policy step, one per critic epoch).
    torch.manual_seed(1000 + seed)
    cg_init = 1e-4 * torch.randn(theta0.numel(), dtype=torch.float64)
    np.random.seed(2000 + seed)  # noqa: NPY002 (SB3 draws its minibatch orders from numpy's global RNG)
    orders = [np.random.permutation(N_STEPS * N_ENVS) for _ in range(1 + CRITIC_EPOCHS)]  # noqa: NPY002
    torch.manual_seed(1000 + seed)
    np.random.seed(2000 + seed)  # noqa: NPY002
    model.train()
    logged = dict(model.logger.name_to_value)

    # Ours. SB3 folds a time limit's γ·V(final obs) into the reward and treats every episode end as
    # terminal; its next values are the next step's stored values, the last step's V(last obs).
    next_value = np.concatenate([values[1:], last_values[None]], axis=0)
    terminated = np.concatenate([starts[1:], last_dones[None]], axis=0).astype(bool)
    end = terminated.copy()
    end[-1] = True
    adv, target = gae(
        _env_major(reward),
        _env_major(values),
        _env_major(next_value),
        _env_major(terminated),
        _env_major(end),
        GAMMA,
        LAM,
    )
    adv_t = torch.as_tensor(adv)
    adv_t = (adv_t - adv_t.mean()) / (adv_t.std() + 1e-8)
    step = trpo_step(
        net,
        obs,
        act,
        adv_t,
        cg_iters=CG_ITERS,
        line_search_steps=10,
        line_search_shrink=0.8,
        cg_init=cg_init * cg_init_scale if use_cg_init else None,
        **opts,
    )
    opt = torch.optim.Adam(value.parameters(), lr=1e-3, eps=1e-5)
    fit_value(
        value,
        opt,
        obs,
        torch.as_tensor(target),
        epochs=CRITIC_EPOCHS,
        minibatch=MINIBATCH,
        generator=torch.Generator().manual_seed(0),
        permutations=[torch.as_tensor(o) for o in orders[1:]],
    )
    return {
        "adv": adv,
        "sb3_adv": sb3_adv,
        "target": target,
        "sb3_returns": sb3_returns,
        "theta0": theta0,
        "value0": value0,
        "ours_actor": flat_params(net),
        "sb3_actor": _sb3_actor_flat(model),
        "ours_value": flat_params(value),
        "sb3_value": _sb3_value_flat(model),
        "step": step,
        "logged": logged,
        "terminations": int(terminated.sum()),
        "act_dim": int(act.shape[1]),
    }


def _relative(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).norm() / b.norm())


CASES = [("InvertedPendulum-v5", 0), ("Pendulum-v1", 1), ("Hopper-v5", 2)]


@pytest.mark.parametrize(("env_id", "seed"), CASES)
def test_one_update_matches_sb3_contrib(monkeypatch, env_id, seed):
    r = _one_update(env_id, seed, monkeypatch)
    assert r["terminations"] > 0  # episode ends inside the batch (Pendulum: its 200-step time limit)
    # GAE and λ-returns on the same rewards, values and episode boundaries.
    np.testing.assert_allclose(r["adv"], r["sb3_adv"], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(r["target"], r["sb3_returns"], rtol=1e-10, atol=1e-10)
    step, logged = r["step"], r["logged"]
    assert logged["train/is_line_search_success"] == 1.0 and step.step_fraction > 0
    # The policy step: the same parameters (relative to the size of the step; the 10 conjugate-gradient
    # iterations amplify float64 round-off to ~1e-5), the same KL and surrogate.
    d_ours, d_sb3 = r["ours_actor"] - r["theta0"], r["sb3_actor"] - r["theta0"]
    assert float(d_sb3.norm()) > 1e-2  # a real step was taken
    assert _relative(d_ours, d_sb3) < 1e-4
    # The KL is quadratic in the step and weighs its high-curvature directions, so the step's round-off shows
    # in it several-fold: on an AMD EPYC (MKL) Pendulum's step agrees to 2.6e-5 and its KL to 1.8e-4.
    assert step.kl == pytest.approx(logged["train/kl_divergence_loss"], rel=1e-3)
    assert step.surrogate_after == pytest.approx(logged["train/policy_objective"], rel=1e-4)
    # The critic fit: the same parameters after the same Adam minibatch steps.
    assert _relative(r["ours_value"] - r["value0"], r["sb3_value"] - r["value0"]) < 1e-9


def test_sb3_contrib_bounds_the_kl_averaged_over_action_dimensions(monkeypatch):
    """On Hopper's 3 actions our default (the KL of the joint Gaussian ≤ max_kl) takes a smaller step than
    sb3-contrib at the same ``target_kl``; the joint KL with 3 × max_kl and 3 × damping is sb3-contrib's
    (its conjugate gradient solves (F/3 + c) x = g, ours (F + 3c) y = g: y = x / 3, so x0 / 3)."""
    sums = _one_update(
        "Hopper-v5",
        2,
        monkeypatch,
        kl_over_actions="sum",
        max_kl=3 * MAX_KL,
        damping=3 * DAMPING,
        cg_init_scale=1 / 3,
    )
    d_sb3 = sums["sb3_actor"] - sums["theta0"]
    assert sums["act_dim"] == 3
    assert _relative(sums["ours_actor"] - sums["theta0"], d_sb3) < 1e-4
    assert sums["step"].kl == pytest.approx(3 * sums["logged"]["train/kl_divergence_loss"], rel=1e-4)
    ours = _one_update(
        "Hopper-v5", 2, monkeypatch, kl_over_actions="sum", line_search_kl="old_new", use_cg_init=False
    )
    d_ours = ours["ours_actor"] - ours["theta0"]
    assert ours["step"].kl <= MAX_KL < sums["step"].kl
    assert float(d_ours.norm()) < 0.8 * float(d_sb3.norm())
    # and sb3-contrib's step gains more surrogate on the same batch (here 0.090 against 0.055)
    assert sums["step"].surrogate_after > 1.3 * ours["step"].surrogate_after > 0
