"""TRPO: conjugate gradient and Fisher-vector products against a dense solve, GAE against a loop,
and a return improvement on a tiny task."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from smoothpolicy.algorithms.trpo import (
    TRPOConfig,
    conjugate_gradient,
    fisher_vector_product,
    flat_params,
    gae,
    gaussian_kl,
    train,
    trpo_preset,
    trpo_step,
)
from smoothpolicy.policies import GaussianMLP, load_policy
from smoothpolicy.runio import UsageError, read_jsonl


def _tiny_net(seed: int = 0) -> tuple[GaussianMLP, torch.Tensor]:
    torch.manual_seed(seed)
    net = GaussianMLP(3, 2, (4,), "tanh", log_std_init=-0.3).double()
    with torch.no_grad():
        net.log_std.copy_(torch.tensor([-0.3, 0.2], dtype=torch.float64))
    feats = torch.randn(20, 3, dtype=torch.float64)
    return net, feats


def _dense_fisher(net: GaussianMLP, feats: torch.Tensor) -> torch.Tensor:
    """Hessian of mean KL(π_θ0 || π_θ) at θ0, by torch.autograd.functional.hessian on flat params."""
    theta0 = flat_params(net).clone()
    with torch.no_grad():
        mean0 = net(feats).clone()
    log_std0 = net.log_std.detach().clone()
    shapes = [p.shape for p in net.parameters()]

    def kl_of(theta: torch.Tensor) -> torch.Tensor:
        params, i = [], 0
        for s in shapes:
            n = int(np.prod(s))
            params.append(theta[i : i + n].view(s))
            i += n
        names = [k for k, _ in net.named_parameters()]
        out = torch.func.functional_call(net, dict(zip(names, params)), (feats,))
        log_std = params[names.index("log_std")]
        return gaussian_kl(mean0, log_std0, out, log_std).mean()

    return torch.autograd.functional.hessian(kl_of, theta0)


def test_fisher_vector_product_matches_dense_fisher():
    net, feats = _tiny_net()
    fisher = _dense_fisher(net, feats)
    p = fisher.shape[0]
    for k in range(3):
        v = torch.randn(p, dtype=torch.float64, generator=torch.Generator().manual_seed(k))
        fvp = fisher_vector_product(net, feats, v, damping=0.1)
        torch.testing.assert_close(fvp, fisher @ v + 0.1 * v, rtol=1e-9, atol=1e-10)


def test_conjugate_gradient_matches_dense_solve():
    net, feats = _tiny_net(1)
    damping = 0.05
    fisher = _dense_fisher(net, feats) + damping * torch.eye(flat_params(net).numel(), dtype=torch.float64)
    b = torch.randn(fisher.shape[0], dtype=torch.float64, generator=torch.Generator().manual_seed(3))
    x = conjugate_gradient(
        lambda v: fisher_vector_product(net, feats, v, damping), b, iters=200, residual_tol=1e-24
    )
    torch.testing.assert_close(x, torch.linalg.solve(fisher, b), rtol=1e-6, atol=1e-8)


def test_conjugate_gradient_on_spd_matrix_few_iterations_exact():
    a = torch.tensor([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]], dtype=torch.float64)
    b = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    x = conjugate_gradient(lambda v: a @ v, b, iters=3)  # exact in n steps for n x n
    torch.testing.assert_close(x, torch.linalg.solve(a, b))


def test_gaussian_kl_matches_torch_distributions():
    g = torch.Generator().manual_seed(0)
    m1, m2 = torch.randn(5, 3, generator=g), torch.randn(5, 3, generator=g)
    s1, s2 = torch.randn(3, generator=g) * 0.3, torch.randn(3, generator=g) * 0.3
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(m1, s1.exp()), torch.distributions.Normal(m2, s2.exp())
    ).sum(-1)
    torch.testing.assert_close(gaussian_kl(m1, s1, m2, s2), ref)


def test_gae_matches_slow_loop():
    rng = np.random.default_rng(0)
    n = 30
    r, v, vn = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    term = np.zeros(n, dtype=bool)
    end = np.zeros(n, dtype=bool)
    term[9], end[9] = True, True  # terminal
    end[19] = True  # truncated: bootstraps with vn[19]
    end[-1] = True
    gamma, lam = 0.9, 0.8
    adv, ret = gae(r, v, vn, term, end, gamma, lam)
    slow = np.zeros(n)
    for t in range(n):
        total, k = 0.0, t
        while True:
            delta = r[k] + gamma * vn[k] * (0.0 if term[k] else 1.0) - v[k]
            total += (gamma * lam) ** (k - t) * delta
            if end[k]:
                break
            k += 1
        slow[t] = total
    np.testing.assert_allclose(adv, slow, rtol=1e-12)
    np.testing.assert_allclose(ret, slow + v, rtol=1e-12)


def test_trpo_step_respects_kl_bound_and_improves_surrogate():
    net, feats = _tiny_net(2)
    net = net.float()
    feats = feats.float()
    act = torch.randn(20, 2, generator=torch.Generator().manual_seed(5))
    adv = torch.randn(20, generator=torch.Generator().manual_seed(6))
    info = trpo_step(
        net,
        feats,
        act,
        adv,
        max_kl=0.01,
        damping=0.01,
        cg_iters=10,
        line_search_steps=10,
        line_search_shrink=0.5,
    )
    assert info.step_fraction > 0
    assert info.kl <= 0.01 + 1e-7
    assert info.surrogate_after > info.surrogate_before


def test_trpo_step_extra_loss_changes_the_step():
    net_a, feats = _tiny_net(4)
    net_a, feats = net_a.float(), feats.float()
    net_b = GaussianMLP(3, 2, (4,), "tanh")
    net_b.load_state_dict(net_a.state_dict())
    act = torch.randn(20, 2, generator=torch.Generator().manual_seed(7))
    adv = torch.randn(20, generator=torch.Generator().manual_seed(8))
    kw = dict(max_kl=0.01, damping=0.01, cg_iters=10, line_search_steps=10, line_search_shrink=0.5)
    trpo_step(net_a, feats, act, adv, **kw)
    trpo_step(net_b, feats, act, adv, extra_loss=lambda n, f: 10.0 * n(f).pow(2).mean(), **kw)
    assert not torch.equal(flat_params(net_a), flat_params(net_b))
    # a zero extra term gives exactly the step of none
    net_c = GaussianMLP(3, 2, (4,), "tanh")
    net_c.load_state_dict(net_b.state_dict())
    net_d = GaussianMLP(3, 2, (4,), "tanh")
    net_d.load_state_dict(net_b.state_dict())
    trpo_step(net_c, feats, act, adv, **kw)
    trpo_step(net_d, feats, act, adv, extra_loss=lambda n, f: 0.0 * n(f).sum(), **kw)
    assert torch.equal(flat_params(net_c), flat_params(net_d))


def test_config_overrides_parse_and_reject():
    from smoothpolicy.config import apply_overrides as config_with_overrides

    cfg = trpo_preset("quick", "Hopper-v5")
    cfg2 = config_with_overrides(cfg, {"batch_size": "100", "policy_hidden": "8,8", "normalize_obs": "false"})
    assert cfg2.batch_size == 100 and cfg2.policy_hidden == (8, 8) and cfg2.normalize_obs is False
    with pytest.raises(UsageError, match="unknown config field 'nope'"):
        config_with_overrides(cfg, {"nope": "1"})
    with pytest.raises(UsageError, match="batch_size"):
        config_with_overrides(cfg, {"batch_size": "abc"})
    with pytest.raises(UsageError, match="max_kl"):
        TRPOConfig(max_kl=-1.0)
    with pytest.raises(UsageError, match="--preset"):
        trpo_preset("huge")


def test_trpo_improves_return_on_inverted_pendulum(tmp_path):
    cfg = TRPOConfig(
        env_id="InvertedPendulum-v5",
        seed=0,
        iterations=12,
        batch_size=2000,
        num_envs=4,
        gamma=0.99,
        gae_lambda=0.97,
        policy_hidden=(32, 32),
        value_hidden=(32, 32),
        eval_every=6,
        eval_episodes=3,
        value_epochs=5,
    )
    train(cfg, tmp_path / "run", progress=False)
    rows = read_jsonl(tmp_path / "run" / "metrics.jsonl")
    assert len(rows) == 12
    first = np.mean([r["train_return"] for r in rows[:2]])
    last = np.mean([r["train_return"] for r in rows[-2:]])
    assert last > 2 * first, (first, last)
    assert all(r["kl"] <= cfg.max_kl + 1e-6 for r in rows)
    # the saved policy maps raw observations to actions within the limits
    policy = load_policy(tmp_path / "run")
    act = policy(torch.zeros(4))
    assert act.shape == (1,) and float(act.detach().abs().max()) <= 3.0
    assert policy.normalizer is not None and float(policy.normalizer.count) == 12 * 2000
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)
    assert state["iteration"] == 12 and math.isfinite(state["best_eval"])


def test_trpo_resume_continues_and_refuses_foreign_folder(tmp_path):
    cfg = TRPOConfig(
        env_id="InvertedPendulum-v5",
        iterations=2,
        batch_size=400,
        num_envs=2,
        policy_hidden=(8,),
        value_hidden=(8,),
        eval_every=1,
        eval_episodes=1,
        value_epochs=1,
    )
    train(cfg, tmp_path / "r", progress=False)
    with pytest.raises(UsageError, match="already holds a run"):
        train(cfg, tmp_path / "r", progress=False)
    from dataclasses import replace

    with pytest.raises(UsageError, match="config differs"):
        train(replace(cfg, batch_size=200), tmp_path / "r", resume=True, progress=False)
    with pytest.raises(UsageError, match="no checkpoint"):
        train(cfg, tmp_path / "empty", resume=True, progress=False)
    train(replace(cfg, iterations=3), tmp_path / "r", resume=True, progress=False)  # extend by one
    assert [r["iteration"] for r in read_jsonl(tmp_path / "r" / "metrics.jsonl")] == [1, 2, 3]
    assert torch.load(tmp_path / "r" / "checkpoint.pt", weights_only=True)["iteration"] == 3


def test_run_episodes_does_not_depend_on_num_envs():
    from smoothpolicy.sim.gym_utils import run_episodes

    def policy(o):
        return 0.5 * o[:, :1]

    a = run_episodes(policy, "InvertedPendulum-v5", 5, seed=3, num_envs=1)
    b = run_episodes(policy, "InvertedPendulum-v5", 5, seed=3, num_envs=4)
    np.testing.assert_array_equal(a.returns, b.returns)
    for x, y in zip(a.obs, b.obs):
        np.testing.assert_array_equal(x, y)


def test_vec_sampler_segments_and_episode_ends():
    from smoothpolicy.sim.gym_utils import VecSampler

    sampler = VecSampler("InvertedPendulum-v5", num_envs=3, seed=0)
    rng = np.random.default_rng(0)
    batch = sampler.sample(lambda o: rng.normal(size=(o.shape[0], 1)) * 3, 100)
    sampler.close()
    per_env = 34  # ceil(100 / 3)
    assert batch.size == 3 * per_env
    ends = batch.end.reshape(3, per_env)
    assert bool(ends[:, -1].all())  # each environment's segment ends at the batch end
    assert bool((batch.terminated <= batch.end).all())
    # within a segment, the next observation is the following observation unless the episode ended
    obs, nxt = batch.obs.reshape(3, per_env, -1), batch.next_obs.reshape(3, per_env, -1)
    cont = ~ends[:, :-1]
    np.testing.assert_array_equal(nxt[:, :-1][cont], obs[:, 1:][cont])
    assert np.abs(batch.act_env).max() <= 3.0 and np.abs(batch.act).max() > 3.0  # clipped for the env only


def test_bad_env_id_is_a_clear_usage_error():
    from smoothpolicy.sim.gym_utils import check_env_id, make_env

    with pytest.raises(UsageError, match="'Hoper-v5' is not a registered Gymnasium environment; use one of"):
        make_env("Hoper-v5")
    assert check_env_id("Hopper-v5") == "Hopper-v5"


def test_sb3_reference_carries_our_hyperparameters():
    from smoothpolicy.algorithms.trpo import sb3_reference, trpo_preset

    cfg = trpo_preset("quick", "InvertedPendulum-v5", seed=3)
    model, env = sb3_reference(cfg)
    try:
        assert env.num_envs == cfg.num_envs and model.n_steps * cfg.num_envs == cfg.batch_size
        assert (model.gamma, model.gae_lambda, model.target_kl) == (cfg.gamma, cfg.gae_lambda, cfg.max_kl)
        assert (model.cg_max_steps, model.cg_damping) == (cfg.cg_iters, cfg.damping)
        assert (model.line_search_shrinking_factor, model.line_search_max_iter) == (
            cfg.line_search_shrink, cfg.line_search_steps)  # fmt: skip
        assert (model.n_critic_updates, model.batch_size) == (cfg.value_epochs, cfg.value_minibatch)
        widths = [m.out_features for m in model.policy.mlp_extractor.policy_net if hasattr(m, "out_features")]
        assert widths == list(cfg.policy_hidden)
    finally:
        env.close()


def test_expert_model_selection_never_reaches_an_evaluation_split(tmp_path, monkeypatch, capsys, tiny_trpo):
    """The resets that choose an expert's policy.pt (recorded as TRPO's loop evaluates) are exactly those
    ``selection_resets`` says, below the val/test resets; a budget that would reach them (2·10⁶) is refused
    by ``expert`` with one sentence and exit 2 before anything is written (the rule gail.py shares)."""
    from dataclasses import replace

    from smoothpolicy.algorithms import gail, trpo
    from smoothpolicy.cli import main
    from smoothpolicy.evaluation import gym_episode_seed

    assert gail.check_selection_resets is trpo.check_selection_resets  # one rule, not two copies
    assert gail.selection_resets is trpo.selection_resets
    seen: list[int] = []
    real = trpo.evaluate_mean_action

    def spy(policy, env_id, episodes, seed):
        seen.extend(range(seed, seed + episodes))  # episode k resets with seed + k
        return real(policy, env_id, episodes, seed)

    monkeypatch.setattr(trpo, "evaluate_mean_action", spy)
    cfg = replace(tiny_trpo, iterations=3, eval_every=2, eval_episodes=2)  # evaluated after iterations 2, 3
    train(cfg, tmp_path / "r", progress=False)
    assert sorted(seen) == [1_001_000, 1_001_001, 1_002_000, 1_002_001]
    assert (min(seen), max(seen)) == trpo.selection_resets(cfg)
    lowest = min(gym_episode_seed(s) for s in ("val", "test"))
    assert lowest == 2_000_000 and max(seen) < lowest
    # the largest accepted budget ends one reset below the splits; one more iteration reaches them
    ok = replace(cfg, iterations=1000, eval_episodes=1000, eval_every=1)
    trpo.check_selection_resets(ok)
    assert trpo.selection_resets(ok) == (1_000_000, lowest - 1)
    with pytest.raises(UsageError, match="would choose policy.pt on resets up to 2000000, which reach"):
        trpo.check_selection_resets(replace(ok, iterations=1001, eval_episodes=1))
    seen.clear()
    for budget in (["--iterations", "1001"], ["--steps", str(1001 * 5000)]):  # quick: batch 5000, 10 episodes
        out = tmp_path / f"long{budget[0]}"
        argv = ["expert", "--env", "InvertedPendulum-v5", "--preset", "quick", "--out", str(out), *budget]
        argv.append("--no-progress")
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "iterations 1001 with eval_episodes 10 would choose policy.pt" in err
        assert not out.exists()  # refused before anything was written
    assert seen == []  # and before any evaluation


def test_common_selection_resets_score_every_iterate_on_the_same_episodes(tmp_path, monkeypatch, tiny_trpo):
    """``eval_resets="common"`` scores every evaluated iterate on the resets 10⁶ + k (the default gives
    iteration ``it`` its own, 10⁶ + 1000·it + k); the training is bitwise the same under both (the
    evaluation has its own environment), policy.pt is the best-scored iterate and scores on those resets
    what the log says, and the split check allows up to 10⁶ episodes, not one more."""
    from dataclasses import replace

    from smoothpolicy.algorithms import trpo

    seen: dict[str, list[list[int]]] = {"per_iteration": [], "common": []}
    real = trpo.evaluate_mean_action
    key = ["per_iteration"]

    def spy(policy, env_id, episodes, seed):
        seen[key[0]].append(list(range(seed, seed + episodes)))
        return real(policy, env_id, episodes, seed)

    monkeypatch.setattr(trpo, "evaluate_mean_action", spy)
    base = replace(tiny_trpo, iterations=3, eval_episodes=2)
    logs = {}
    for mode in ("per_iteration", "common"):
        key[0] = mode
        cfg = replace(base, eval_resets=mode)
        assert trpo.selection_resets(cfg) == (
            (1_000_000, 1_002_001) if mode == "per_iteration" else (1_000_000, 1_000_001)
        )
        logs[mode] = list(read_jsonl(train(cfg, tmp_path / mode, progress=False) / "metrics.jsonl"))
    assert seen["per_iteration"] == [[1_000_000, 1_000_001], [1_001_000, 1_001_001], [1_002_000, 1_002_001]]
    assert seen["common"] == [[1_000_000, 1_000_001]] * 3
    for a, b in zip(logs["per_iteration"], logs["common"], strict=True):
        assert a["train_return"] == b["train_return"] and a["kl"] == b["kl"]  # the same training
    a, b = (load_policy(tmp_path / m / "policy-last.pt") for m in ("per_iteration", "common"))
    for x, y in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert torch.equal(x, y)
    common = logs["common"]
    best = max(common, key=lambda r: r["eval_return"])
    kept = load_policy(tmp_path / "common" / "policy.pt")
    assert real(kept, base.env_id, 2, 1_000_000) == best["eval_return"]
    last = load_policy(tmp_path / "common" / "policy-last.pt")
    assert real(last, base.env_id, 2, 1_000_000) == common[-1]["eval_return"]
    ok = replace(base, eval_resets="common", iterations=5000, eval_episodes=1_000_000)
    trpo.check_selection_resets(ok)  # 5000 iterations would be refused with their own resets
    with pytest.raises(UsageError, match="reach the evaluation splits' resets .* with eval_resets 'common'"):
        trpo.check_selection_resets(replace(ok, eval_episodes=1_000_001))
    with pytest.raises(UsageError, match="which reach"):
        trpo.check_selection_resets(replace(ok, eval_resets="per_iteration", eval_episodes=1))
