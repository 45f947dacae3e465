"""GAIL / SPaCIL: the discriminator, which gradients each smoothness term changes, λ = 0 is GAIL."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from smoothpolicy.algorithms.gail import (
    Discriminator,
    GAILConfig,
    cost_from_logit,
    cost_smoothness,
    discriminator_loss,
    gail_preset,
    mixed_pairs,
    policy_smoothness,
    policy_smoothness_term,
    reward_from_logit,
    train,
)
from smoothpolicy.algorithms.trpo import TRPOConfig, build_actor_critic, paper_init_
from smoothpolicy.datasets import DemonstrationDataset
from smoothpolicy.runio import UsageError, read_jsonl

ENV = "InvertedPendulum-v5"


def _demos(path, episodes: int = 3) -> str:
    """Demonstrations of a hand-made stabilizing controller on InvertedPendulum (no training needed)."""
    from smoothpolicy.sim.gym_utils import run_episodes

    gain = torch.tensor([[1.0, 10.0, 1.0, 2.0]])  # u = K s keeps the pole up for a while
    ep = run_episodes(lambda o: (o @ gain.T).clamp(-3, 3), ENV, episodes, seed=0)
    DemonstrationDataset(
        observations=np.concatenate(ep.obs),
        actions=np.concatenate(ep.act),
        returns=ep.returns,
        lengths=ep.lengths,
        env_id=ENV,
        env_version={"gymnasium": "test"},
        seed=0,
    ).save(path)
    return str(path)


def _tiny(
    trpo: TRPOConfig, demos: str, lambda1: float = 0.0, lambda2: float = 0.0, iterations: int = 1
) -> GAILConfig:
    """GAIL/SPaCIL of ``iterations`` iterations with the ``tiny_trpo`` generator (conftest.py)."""
    trpo = replace(trpo, iterations=iterations)
    return GAILConfig(
        trpo=trpo,
        demos=demos,
        lambda1=lambda1,
        lambda2=lambda2,
        final_eval_episodes=0,
        disc_updates=2,
        eps=0.5,  # a large ball makes the terms big enough to move parameters visibly
        pgd_step=0.5,
    )


def _state(run) -> dict:
    return torch.load(run / "checkpoint.pt", weights_only=True)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_discriminator_separates_expert_from_random_data():
    g = torch.Generator().manual_seed(0)
    n, obs_dim, act_dim = 512, 6, 2
    expert_obs = torch.randn(n, obs_dim, generator=g) * 0.3 + 1.0
    expert_act = torch.tanh(expert_obs[:, :act_dim])  # a deterministic expert policy
    agent_obs = torch.randn(n, obs_dim, generator=g) * 0.3 + 1.0  # same states, random actions
    agent_act = torch.rand(n, act_dim, generator=g) * 2 - 1
    disc = Discriminator(obs_dim, act_dim, (100, 100), "tanh", expert_obs.mean(0), expert_obs.std(0))
    paper_init_(disc.net, g)
    opt = torch.optim.Adam(disc.parameters(), lr=0.01)
    for _ in range(300):
        loss = discriminator_loss(disc, agent_obs, agent_act, expert_obs, expert_act)
        opt.zero_grad()
        loss.backward()
        opt.step()
    test_obs = torch.randn(n, obs_dim, generator=g) * 0.3 + 1.0
    with torch.no_grad():
        logit_expert = disc(test_obs, torch.tanh(test_obs[:, :act_dim]))
        logit_random = disc(test_obs, torch.rand(n, act_dim, generator=g) * 2 - 1)
    assert float((logit_expert < 0).float().mean()) > 0.9  # D(agent) < 1/2 on expert pairs
    assert float((logit_random > 0).float().mean()) > 0.9
    # the generator's reward is higher on expert-like pairs, and never negative
    r_exp = reward_from_logit(logit_expert, "positive")
    r_rand = reward_from_logit(logit_random, "positive")
    assert float(r_exp.mean()) > 10 * float(r_rand.mean()) and bool((r_rand >= 0).all())


def test_cost_and_reward_definitions():
    logit = torch.tensor([-3.0, 0.0, 2.0])
    torch.testing.assert_close(cost_from_logit(logit), torch.log(torch.sigmoid(logit)))
    torch.testing.assert_close(reward_from_logit(logit, "positive"), -torch.log(torch.sigmoid(logit)))
    torch.testing.assert_close(reward_from_logit(logit, "logit"), -logit)


def test_jeffreys_with_fixed_sigma_matches_general_formula_in_float64():
    from smoothpolicy.smoothness import jeffreys

    g = torch.Generator().manual_seed(1)
    p, q = (
        torch.randn(7, 3, generator=g, dtype=torch.float64),
        torch.randn(7, 3, generator=g, dtype=torch.float64),
    )
    sigma = 0.7
    kl = torch.distributions.kl_divergence
    n_p, n_q = torch.distributions.Normal(p, sigma), torch.distributions.Normal(q, sigma)
    ref = 0.5 * kl(n_p, n_q).sum(-1) + 0.5 * kl(n_q, n_p).sum(-1)
    torch.testing.assert_close(jeffreys(p, q, sigma), ref)
    torch.testing.assert_close(jeffreys((p, torch.tensor(sigma)), (q, torch.tensor(sigma))), ref)
    tiny = jeffreys(torch.zeros(1, 2), torch.full((1, 2), 1e-5), 1.0)
    assert float(tiny) > 0  # no float32 cancellation


def test_policy_smoothness_gradient_reaches_policy_only_and_cost_smoothness_discriminator_only():
    g = torch.Generator().manual_seed(0)
    cfg = GAILConfig(eps=0.1, pgd_step=0.1)
    policy, value = build_actor_critic(
        TRPOConfig(policy_hidden=(8, 8), value_hidden=(8,)), 4, 2, None, None, g
    )
    disc = Discriminator(4, 2, (8, 8), "tanh", torch.zeros(4), torch.ones(4))
    paper_init_(disc.net, g)
    obs = torch.randn(32, 4, generator=g)
    # policy term: gradient on the mean network only (not log-std, value or discriminator)
    x, delta = policy_smoothness_term(policy.net, obs, cfg, g)
    assert bool((delta.norm(dim=1) <= cfg.eps + 1e-6).all())
    r_pi = policy_smoothness(policy.net, x, delta, 1.0)
    r_pi.backward()
    assert float(r_pi.detach()) > 0
    named = dict(policy.net.mean_net.named_parameters())
    last_bias = list(named)[-1]  # μ(s) − μ(s̃) does not depend on the output bias
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for k, p in named.items() if k != last_bias)
    assert float(named[last_bias].grad.abs().sum()) == 0.0
    assert policy.net.log_std.grad is None
    assert all(p.grad is None for p in list(value.parameters()) + list(disc.parameters()))
    # cost term: gradient on the discriminator only
    policy.zero_grad()
    mix_obs, mix_act = mixed_pairs(
        obs, torch.randn(32, 2, generator=g), obs + 1, torch.randn(32, 2, generator=g), 64, g
    )
    r_c = cost_smoothness(disc, mix_obs, mix_act, cfg, g)
    r_c.backward()
    assert float(r_c.detach()) > 0
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in disc.net.parameters())
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in policy.parameters())


def test_mixed_pairs_lie_between_expert_and_agent_rows():
    g = torch.Generator().manual_seed(0)
    agent = torch.zeros(10, 3)
    expert = torch.ones(5, 3)
    obs, act = mixed_pairs(agent, torch.zeros(10, 1), expert, torch.ones(5, 1), 200, g)
    assert obs.shape == (200, 3) and act.shape == (200, 1)
    zeta = obs[:, 0]
    assert bool((zeta >= 0).all() and (zeta < 1).all()) and float(zeta.std()) > 0.2  # ζ ~ U[0, 1)
    torch.testing.assert_close(obs, zeta[:, None].expand(-1, 3))  # the same ζ for a pair's s and a
    torch.testing.assert_close(act[:, 0], zeta)


@pytest.fixture(scope="module")
def one_iteration_runs(tmp_path_factory, tiny_trpo):
    root = tmp_path_factory.mktemp("gail")
    demos = _demos(root / "demos.npz")
    runs = {}
    for name, l1, l2 in (("gail", 0.0, 0.0), ("pol", 1.0, 0.0), ("cost", 0.0, 10.0)):
        runs[name] = train(_tiny(tiny_trpo, demos, l1, l2), root / name, progress=False)
    return demos, runs


def test_lambda1_changes_policy_update_only(one_iteration_runs):
    _, runs = one_iteration_runs
    base, pol = _state(runs["gail"]), _state(runs["pol"])
    assert not _same(base["policy"], pol["policy"])
    assert _same(base["disc"], pol["disc"])
    assert _same(base["value"], pol["value"])
    assert read_jsonl(runs["pol"] / "metrics.jsonl")[0]["policy_reg"] > 0


def test_lambda2_changes_discriminator_update_only(one_iteration_runs):
    _, runs = one_iteration_runs
    base, cost = _state(runs["gail"]), _state(runs["cost"])
    assert _same(base["policy"], cost["policy"])
    assert _same(base["value"], cost["value"])
    assert not _same(base["disc"], cost["disc"])
    assert read_jsonl(runs["cost"] / "metrics.jsonl")[0]["cost_reg"] > 0


def test_spacil_with_zero_lambdas_is_exactly_gail(one_iteration_runs, tmp_path):
    from smoothpolicy.cli import main

    demos, runs = one_iteration_runs
    common = [
        "--env",
        ENV,
        "--demos",
        demos,
        "--seed",
        "3",
        "--iterations",
        "1",
        "--batch-size",
        "400",
        "--no-progress",
    ]
    sets = [
        "--set",
        "trpo.num_envs=2",
        "--set",
        "trpo.policy_hidden=16,16",
        "--set",
        "trpo.value_hidden=16",
        "--set",
        "trpo.eval_episodes=1",
        "--set",
        "trpo.value_epochs=1",
        "--set",
        "final_eval_episodes=0",
        "--set",
        "disc_updates=2",
        "--set",
        "trpo.eval_every=1",
    ]
    assert main(["train", "gail", *common, *sets, "--out", str(tmp_path / "g")]) == 0
    assert (
        main(
            [
                "train",
                "spacil",
                *common,
                *sets,
                "--lambda1",
                "0",
                "--lambda2",
                "0",
                "--out",
                str(tmp_path / "s"),
            ]
        )
        == 0
    )
    g, s = _state(tmp_path / "g"), _state(tmp_path / "s")
    for key in ("policy", "value", "disc"):
        assert _same(g[key], s[key]), key
    # and both equal the library run with the same settings
    ref = _state(runs["gail"])
    for key in ("policy", "value", "disc"):
        assert _same(g[key], ref[key]), key


def test_presets_follow_table3():
    sp = gail_preset("paper", "Reacher-v5", smooth=True)
    assert (sp.lambda1, sp.lambda2, sp.eps, sp.pgd_step) == (0.01, 0.001, 0.01, 0.02)
    assert sp.trpo.batch_size == 5000 and sp.trpo.iterations == 200 and sp.trpo.gamma == 0.99
    hp = gail_preset("paper", "Hopper-v5", smooth=True)
    assert (hp.lambda1, hp.lambda2) == (0.001, 0.001)
    assert hp.trpo.batch_size == 50000 and hp.trpo.iterations == 500 and hp.trpo.gae_lambda == 0.99
    assert hp.trpo.policy_hidden == (400, 300) and hp.disc_hidden == (100, 100) and hp.disc_lr == 0.01
    g = gail_preset("quick", "Hopper-v5", smooth=False)
    assert (g.lambda1, g.lambda2) == (0.0, 0.0) and g.algorithm == "gail"
    q = gail_preset("quick", "Hopper-v5", smooth=True)  # the quick weights that show the effect on Hopper
    assert (q.lambda1, q.lambda2) == (3000.0, 1.0) and q.trpo.iterations == 200  # docs/TUNING.md
    assert (
        g.trpo.iterations == 200 and gail_preset("quick", "Walker2d-v5", smooth=False).trpo.iterations == 100
    )
    assert (gail_preset("quick", "Reacher-v5", smooth=True).lambda1, q.eps) == (0.01, 0.01)  # else Table 3
    assert replace(g, lambda2=0.1).algorithm == "spacil"


def test_demonstrations_for_another_env_are_refused(one_iteration_runs, tmp_path, tiny_trpo):
    demos, _ = one_iteration_runs
    cfg = _tiny(tiny_trpo, demos)
    with pytest.raises(
        UsageError, match="holds 'InvertedPendulum-v5' demonstrations but --env is 'Hopper-v5'"
    ):
        train(replace(cfg, trpo=replace(cfg.trpo, env_id="Hopper-v5")), tmp_path / "x", progress=False)
    with pytest.raises(UsageError, match="--demos is required"):
        train(replace(cfg, demos=""), tmp_path / "y", progress=False)


def test_gail_resume_and_final_evaluation(one_iteration_runs, tmp_path, tiny_trpo):
    demos, _ = one_iteration_runs
    cfg = replace(_tiny(tiny_trpo, demos, 0.1, 0.1, iterations=1), final_eval_episodes=2, j_trajectories=2)
    run = train(cfg, tmp_path / "r", progress=False)
    run = train(
        replace(cfg, trpo=replace(cfg.trpo, iterations=2)), tmp_path / "r", resume=True, progress=False
    )
    assert [r["iteration"] for r in read_jsonl(run / "metrics.jsonl")] == [1, 2]
    import json

    final = json.loads((run / "eval-final.json").read_text())
    assert final["episodes"] == 2 and final["j_trajectories"] == 2 and final["J"] > 0
    assert final["J_raw"] > 0 and final["j_space"] == "normalized"
    assert final["algorithm"] == "spacil" and final["split"] == "test"
    assert final["reset_seeds"] == [2_000_000, 2_000_001]
    # a run from before final_eval_split existed resumes, and the split is an evaluation-only choice
    cfg_file = run / "config.json"
    saved = json.loads(cfg_file.read_text())
    del saved["config"]["final_eval_split"]
    cfg_file.write_text(json.dumps(saved))
    val_cfg = replace(cfg, trpo=replace(cfg.trpo, iterations=3), final_eval_split="val")
    run = train(val_cfg, tmp_path / "r", resume=True, progress=False)
    # the val evaluation has its own file, as every split's (eval-val-*.json); the test one is kept
    assert json.loads((run / "eval-final.json").read_text()) == final
    val = json.loads((run / "eval-val-final.json").read_text())
    assert val["split"] == "val" and val["reset_seeds"] == [3_000_000, 3_000_001]
    seen = set(final["reset_seeds"] + final["j_reset_seeds"])
    assert not seen & set(val["reset_seeds"] + val["j_reset_seeds"])
    # the choice of policy.pt looked at neither split: its resets (iterations 0-2, one episode each)
    assert final["selection_resets"] == [1_000_000, 1_001_000] and val["selection_resets"] == [
        1_000_000,
        1_002_000,
    ]
    assert val["selection_resets"][1] < min(seen | set(val["reset_seeds"] + val["j_reset_seeds"]))
    with pytest.raises(UsageError, match="final_eval_split must be one of"):
        replace(cfg, final_eval_split="train")


def test_ctrl_c_saves_and_resume_continues(one_iteration_runs, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    demos, _ = one_iteration_runs
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "smoothpolicy.cli", "train", "gail", "--env", ENV, "--demos", demos]
    argv += ["--out", str(out), "--iterations", "1000", "--batch-size", "200", "--no-progress"]
    argv += ["--set", "trpo.num_envs=1", "--set", "trpo.policy_hidden=8", "--set", "trpo.value_hidden=8"]
    argv += [
        "--set",
        "trpo.value_epochs=1",
        "--set",
        "final_eval_episodes=0",
        "--set",
        "trpo.eval_every=1000",
    ]
    # SIGINT at its default in the child: a background job of a non-interactive shell (`pytest &`) starts
    # with SIGINT ignored, and Python then installs no KeyboardInterrupt handler (the child would never stop)
    proc = subprocess.Popen(
        argv,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while not (out / "checkpoint.pt").exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        assert (out / "checkpoint.pt").exists()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert (out / "policy-last.pt").is_file()
    done = torch.load(out / "checkpoint.pt", weights_only=True)["iteration"]
    rows = read_jsonl(out / "metrics.jsonl")
    assert len(rows) >= done >= 1
    from smoothpolicy.cli import main

    argv2 = [a for a in argv[3:] if a != "1000"]
    argv2[argv2.index("--iterations") + 1 : argv2.index("--iterations") + 1] = [str(done + 1)]
    assert main([*argv2, "--resume"]) == 0
    assert [r["iteration"] for r in read_jsonl(out / "metrics.jsonl")] == list(range(1, done + 2))


def test_model_selection_never_looks_at_an_evaluation_split(
    one_iteration_runs, tmp_path, monkeypatch, capsys, tiny_trpo
):
    """The resets that choose policy.pt (TRPO's loop, recorded here) are those ``selection_resets`` says, and
    a run whose selection would reach the val/test resets (2·10⁶ and up) is refused before any work."""
    from smoothpolicy.algorithms import trpo
    from smoothpolicy.algorithms.gail import check_selection_resets, selection_resets
    from smoothpolicy.cli import main
    from smoothpolicy.evaluation import gym_episode_seed

    demos, _ = one_iteration_runs
    seen = []
    real = trpo.evaluate_mean_action

    def spy(policy, env_id, episodes, seed):
        seen.extend(range(seed, seed + episodes))  # episode k resets with seed + k
        return real(policy, env_id, episodes, seed)

    monkeypatch.setattr(trpo, "evaluate_mean_action", spy)
    cfg = _tiny(tiny_trpo, demos, iterations=2)
    cfg = replace(cfg, trpo=replace(cfg.trpo, eval_episodes=2))
    train(cfg, tmp_path / "r", progress=False)
    assert (min(seen), max(seen)) == selection_resets(cfg.trpo) == (1_000_000, 1_001_001)
    # the largest accepted budget stays below the lowest split's resets; one more iteration reaches them
    lowest = min(gym_episode_seed(s) for s in ("val", "test"))
    ok = replace(cfg.trpo, iterations=1000, eval_episodes=1000)
    check_selection_resets(ok)
    assert selection_resets(ok)[1] == lowest - 1
    with pytest.raises(UsageError, match="would choose policy.pt on resets up to 2000000, which reach"):
        check_selection_resets(replace(ok, iterations=1001, eval_episodes=1))
    out = tmp_path / "long"
    argv = ["train", "gail", "--env", ENV, "--demos", demos, "--out", str(out), "--iterations", "1001"]
    assert main([*argv, "--no-progress"]) == 2
    assert "iterations 1001 with eval_episodes 5 would choose policy.pt" in capsys.readouterr().err
    assert not out.exists()  # refused before anything was written


def test_train_prints_the_final_evaluation_it_wrote(one_iteration_runs, tmp_path, capsys):
    """``train gail`` prints the final evaluation of ``final_eval_split`` that this call wrote: the test file,
    then after a resume on val the val file (not the stale test one beside it), then the test file written
    again by a resume on test."""
    import json

    from smoothpolicy.cli import main

    demos, _ = one_iteration_runs
    out = tmp_path / "run"
    argv = ["train", "gail", "--env", ENV, "--demos", demos, "--seed", "3", "--batch-size", "400"]
    argv += ["--out", str(out), "--no-progress", "--final-eval-episodes", "2", "--j-trajectories", "2"]
    for field in ("num_envs=2", "policy_hidden=16,16", "value_hidden=16", "eval_episodes=1", "value_epochs=1",
                  "eval_every=1"):  # fmt: skip
        argv += ["--set", f"trpo.{field}"]

    def printed(extra) -> list[dict]:
        """The JSON printed before the last line (``gail run written to ...``), as a list of 0 or 1."""
        assert main([*argv, *extra]) == 0
        *head, last = capsys.readouterr().out.strip().splitlines()
        assert last == f"gail run written to {out}"
        return [json.loads("\n".join(head))] if head else []

    first = printed(["--iterations", "1"])
    test_file = json.loads((out / "eval-final.json").read_text())
    assert first == [test_file] and test_file["split"] == "test"
    second = printed(["--iterations", "2", "--resume", "--final-eval-split", "val"])
    val_file = json.loads((out / "eval-val-final.json").read_text())
    assert second == [val_file] and val_file["split"] == "val" and val_file["iterations"] == 2
    assert json.loads((out / "eval-final.json").read_text()) == test_file  # still there, not printed
    third = printed(["--iterations", "3", "--resume"])  # back on test: the file written again, printed fresh
    assert third == [json.loads((out / "eval-final.json").read_text())] and third[0]["iterations"] == 3


def test_bc_warm_start_fits_the_demonstrations_and_leaves_the_std(tmp_path, tiny_trpo):
    """The warm start: the normalizer holds the demonstrations' statistics (closed form), the mean network's
    error on them falls far below the start's, the log std is untouched, and its own generator makes it
    repeatable without touching the run's stream."""
    from smoothpolicy.algorithms.gail import bc_warm_start

    data = DemonstrationDataset.load(_demos(tmp_path / "d.npz"))
    obs = torch.as_tensor(data.observations, dtype=torch.float32)
    act = torch.as_tensor(data.actions, dtype=torch.float32)
    cfg = replace(GAILConfig(trpo=tiny_trpo), bc_epochs=150, bc_lr=3e-3, bc_batch=32)

    def fresh():
        gen = torch.Generator().manual_seed(0)
        return build_actor_critic(tiny_trpo, 4, 1, [-3.0], [3.0], gen)[0], gen

    policy, gen = fresh()
    state = gen.get_state()
    before, after = bc_warm_start(policy, obs, act, cfg)
    assert torch.equal(gen.get_state(), state)  # the run's generator drew nothing
    assert float(policy.normalizer.count) == obs.shape[0]
    assert torch.allclose(policy.normalizer.mean.float(), obs.mean(0), atol=1e-5)
    assert torch.allclose(policy.normalizer.var.float(), obs.var(0, unbiased=False), rtol=1e-4)
    with torch.no_grad():
        mse = float(((policy.unclamped(obs) - act) ** 2).mean())
    assert mse == pytest.approx(after, rel=1e-6) and after < 0.05 * before
    assert torch.equal(policy.net.log_std, torch.full_like(policy.net.log_std, tiny_trpo.log_std_init))
    again, _ = fresh()
    bc_warm_start(again, obs, act, cfg)
    assert _same(policy.state_dict(), again.state_dict())


def test_gail_with_bc_warm_start_records_it_and_old_runs_resume(one_iteration_runs, tmp_path, tiny_trpo):
    import json

    demos, runs = one_iteration_runs
    cfg = replace(_tiny(tiny_trpo, demos), bc_epochs=5)
    run = train(cfg, tmp_path / "bc", progress=False)
    first = read_jsonl(run / "metrics.jsonl")[0]
    assert first["bc_mse_after"] < first["bc_mse_before"]
    assert not _same(_state(run)["policy"], _state(runs["gail"])["policy"])
    # resumed, it continues the checkpoint's policy and records no second warm start
    train(replace(cfg, trpo=replace(cfg.trpo, iterations=2)), run, resume=True, progress=False)
    second = read_jsonl(run / "metrics.jsonl")[1]
    assert second["iteration"] == 2 and "bc_mse_before" not in second
    # a GAIL run saved before the warm start existed resumes as one without it
    saved = json.loads((runs["gail"] / "config.json").read_text())
    for k in ("bc_epochs", "bc_lr", "bc_batch"):
        del saved["config"][k]
    old = tmp_path / "old"
    import shutil

    shutil.copytree(runs["gail"], old)
    (old / "config.json").write_text(json.dumps(saved))
    more = replace(_tiny(tiny_trpo, demos), trpo=replace(tiny_trpo, iterations=2))
    train(more, old, resume=True, progress=False)
    assert [r["iteration"] for r in read_jsonl(old / "metrics.jsonl")] == [1, 2]
    with pytest.raises(UsageError, match="bc_epochs"):
        replace(cfg, bc_epochs=-1)
    with pytest.raises(UsageError, match="bc_batch"):
        replace(cfg, bc_batch=0)
