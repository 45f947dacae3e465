"""VERONICA: the ADMM loop, the PL update, resume, and configuration errors (tiny cart-pole runs)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from smoothpolicy.algorithms.veronica import VeronicaConfig, pl_update, preset, train
from smoothpolicy.cli import main
from smoothpolicy.policies import load_policy, make_policy
from smoothpolicy.runio import UsageError, read_jsonl
from smoothpolicy.smoothness import KINDS
from smoothpolicy.tasks import make_task

TINY = dict(num_trajectories=4, epochs=3, batch_size=128, eval_episodes=3, workers=0, admm_iterations=2,
            patience=5, solver_max_iter=100, holdout=2)  # fmt: skip


def tiny(**kw) -> VeronicaConfig:
    return preset("cartpole-swingup", "quick", **{**TINY, **kw})


def test_pl_update_decreases_its_objective_and_u_is_the_exact_minimizer():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(0)
    N, T = 3, 5
    X = rng.normal(size=(N, T + 1, task.nx))
    U = rng.normal(size=(N, T, task.nu)) * 10
    lam_X, lam_U = rng.normal(size=X.shape) * 0.1, rng.normal(size=U.shape)
    goals = task.sample_goals(N, rng)
    policy = make_policy("mlp", task.obs_dim, task.nu, (16,), normalize=False, generator_seed=0)
    kw = dict(rho_x=1.0, rho_u=1.0, weight=1.0, lr=1e-2, device=torch.device("cpu"))
    X0, _U0, before0, after0 = pl_update(task, policy, X, U, lam_X, lam_U, goals, steps=0, **kw)
    np.testing.assert_allclose(X0, X + lam_X, rtol=1e-6, atol=1e-6)  # x starts at the proximal point
    assert after0 == pytest.approx(before0)
    X1, U1, before1, after1 = pl_update(task, policy, X, U, lam_X, lam_U, goals, steps=30, **kw)
    assert before1 == pytest.approx(before0)
    assert after1 < before1
    np.testing.assert_array_equal(X1[:, T], (X + lam_X)[:, T])  # the terminal state has no BC term

    # For fixed x, u_PL is the exact minimizer: any perturbation of U raises the objective.
    def objective(Xp, Up):
        obs = torch.as_tensor(task.observation(Xp[:, :T], goals[:, None, :]), dtype=torch.float32)
        with torch.no_grad():
            pi = policy.unclamped(obs.reshape(N * T, -1)).double().numpy().reshape(N, T, -1)
        return (np.sum((pi - Up) ** 2) + 0.5 * np.sum((X + lam_X - Xp)[:, :T] ** 2)
                + 0.5 * np.sum((U + lam_U - Up) ** 2))  # fmt: skip

    base = objective(X1, U1)
    for _ in range(5):
        assert objective(X1, U1 + 1e-2 * rng.normal(size=U1.shape)) > base


def test_tiny_admm_run_logs_q_bc_and_residuals_and_the_primal_residual_falls(tmp_path):
    result = train(tiny(admm_iterations=3), tmp_path / "run", progress=False)
    records = read_jsonl(tmp_path / "run" / "metrics.jsonl")
    assert [r["iteration"] for r in records] == [0, 1, 2]
    for r in records:
        for key in (
            "q_bc",
            "reg",
            "primal_residual",
            "dual_residual",
            "to_cost_mean",
            "time_to",
            "time_policy",
        ):
            assert np.isfinite(r[key]), key
        assert (
            r["to_converged"] + r["to_not_converged"] + r["to_diverged"]
            == r["trajectories_used"] + r["to_diverged"]
        )
    assert records[-1]["primal_residual"] < records[0]["primal_residual"]
    assert (tmp_path / "run" / "policy.pt").exists() and (tmp_path / "run" / "checkpoint.pt").exists()
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["algorithm"] == "veronica" and saved["config"]["task"] == "cartpole-swingup"
    assert list((tmp_path / "run" / "tb").iterdir())
    loaded = load_policy(tmp_path / "run")
    obs = torch.randn(5, make_task("cartpole-swingup").obs_dim)
    torch.testing.assert_close(loaded(obs), result.policy(obs))
    assert result.evaluation["episodes"] == 3


@pytest.mark.parametrize("on_policy", [0, 3])
def test_resume_after_a_kill_gives_the_same_policy(tmp_path, on_policy):
    cfg = tiny(on_policy=on_policy, admm_iterations=3 if on_policy else 2)
    full = train(cfg, tmp_path / "full", progress=False)
    if on_policy:  # visited states accumulate (none after the last update) and are checkpointed
        assert [r["visited"] for r in full.records] == [3, 6, 6]
        assert np.isfinite(full.records[0]["visited_task_error"])

    class Killed(Exception):
        pass

    def kill(iteration, phase):
        if (iteration, phase) == (1, "pl"):
            raise Killed

    with pytest.raises(Killed):
        train(cfg, tmp_path / "killed", progress=False, on_phase=kill)
    assert len(read_jsonl(tmp_path / "killed" / "metrics.jsonl")) == 1
    resumed = train(cfg, tmp_path / "killed", resume=True, progress=False)
    for a, b in zip(full.policy.state_dict().values(), resumed.policy.state_dict().values()):
        assert torch.equal(a, b)
    assert [r["q_bc"] for r in full.records] == [r["q_bc"] for r in resumed.records]


@pytest.mark.parametrize("reg", KINDS)
def test_every_regularizer_kind_trains(tmp_path, reg):
    result = train(
        tiny(reg=reg, algorithm="bc", eval_episodes=0, admm_iterations=1), tmp_path / reg, progress=False
    )
    (record,) = result.records
    assert np.isfinite(record["q_bc"])
    assert (record["reg"] == 0.0) == (reg == "none")


def test_a_spectral_norm_run_trains_and_its_policy_file_keeps_the_option(tmp_path):
    cfg = tiny(reg="none", spectral_norm=True, algorithm="bc", eval_episodes=0, admm_iterations=1)
    result = train(cfg, tmp_path / "sn", progress=False)
    policy = load_policy(tmp_path / "sn")
    assert policy.spec.spectral_norm
    norms = [
        torch.linalg.matrix_norm(m.weight.detach().double(), 2)
        for m in policy.net.net
        if hasattr(m, "weight")
    ]
    assert max(float(n) for n in norms) <= 1 + 1e-3
    x = torch.randn(4, policy.spec.obs_dim)
    assert torch.equal(policy(x), result.policy.eval()(x))


def test_bad_configurations_get_clear_errors(tmp_path):
    with pytest.raises(UsageError, match="task 'kuka9' is not registered"):
        VeronicaConfig(task="kuka9").validate()
    with pytest.raises(UsageError, match=f"reg must be one of {', '.join(KINDS)}, got 'adv'"):
        dataclasses.replace(VeronicaConfig(), reg="adv").validate()
    with pytest.raises(UsageError, match="epochs must be an integer >= 0, got -1"):
        tiny(epochs=-1)
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(UsageError, match="exists and is not a folder"):
        train(tiny(), blocker, progress=False)
    train(tiny(algorithm="bc", eval_episodes=0), tmp_path / "cp", progress=False)
    with pytest.raises(UsageError, match="already holds a run; pass --resume"):
        train(tiny(algorithm="bc"), tmp_path / "cp", progress=False)
    with pytest.raises(UsageError, match="is a run of task 'cartpole-swingup', not 'kuka3-reach'"):
        train(preset("kuka3-reach", "quick"), tmp_path / "cp", resume=True, progress=False)


def test_cli_errors_exit_2_with_one_sentence(tmp_path, capsys):
    assert main(["train", "veronica", "--task", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "task 'nope' is not registered" in capsys.readouterr().err
    assert (
        main(
            [
                "train",
                "veronica",
                "--task",
                "cartpole-swingup",
                "--epochs",
                "-3",
                "--out",
                str(tmp_path / "y"),
            ]
        )
        == 2
    )
    assert "epochs must be an integer >= 0, got -3" in capsys.readouterr().err
    assert (
        main(["train", "bc", "--task", "cartpole-swingup", "--reg", "adv", "--out", str(tmp_path / "z")]) == 2
    )
    assert "reg must be one of" in capsys.readouterr().err


def test_a_non_finite_loss_stops_the_policy_update_with_a_clear_message():
    from smoothpolicy.algorithms.policy_fit import FitConfig, NonFiniteLossError, fit_policy

    task = make_task("cartpole-swingup")
    policy = make_policy("mlp", task.obs_dim, task.nu, (8,), generator_seed=0)
    X = torch.zeros(16, task.nx)
    U = torch.full((16, task.nu), float("inf"))
    with pytest.raises(NonFiniteLossError, match="the policy loss became inf at epoch 1"):
        fit_policy(task, policy, X, U, torch.zeros(16, task.nq), FitConfig(epochs=1),
                   generator=torch.Generator().manual_seed(0))  # fmt: skip


def test_feedback_augmentation_labels_follow_the_local_feedback_law_and_the_limits():
    from smoothpolicy.algorithms.veronica import feedback_augmentation

    rng = np.random.default_rng(0)
    N, T, nx, nu = 2, 4, 3, 2
    X, U = rng.normal(size=(N, T + 1, nx)), rng.normal(size=(N, T, nu))
    K = rng.normal(size=(N, T, nu, nx)) * 50
    lb, ub = np.full(nu, -3.0), np.full(nu, 3.0)
    std = np.array([0.1, 0.2, 0.3])
    Xa, Ua = feedback_augmentation(X, U, K, 3, std, np.random.default_rng(1), lb, ub)
    assert Xa.shape == (N, 3 * T, nx) and Ua.shape == (N, 3 * T, nu)
    clipped = 0
    for i in range(N):
        for c in range(3):
            for t in range(T):
                xi = Xa[i, c * T + t] - X[i, t]
                expected = np.clip(U[i, t] - K[i, t] @ xi, lb, ub)
                np.testing.assert_allclose(Ua[i, c * T + t], expected, rtol=1e-12)
                clipped += int(np.any(np.abs(U[i, t] - K[i, t] @ xi) > 3.0))
    assert clipped > 0  # the limits were exercised
    deviations = (Xa.reshape(N, 3, T, nx) - X[:, None, :T]).reshape(-1, nx)
    np.testing.assert_allclose(deviations.std(0) / std, 1.0, atol=0.5)


def test_pick_and_place_trains_one_policy_on_both_modes_and_reports_each(tmp_path):
    cfg = preset("kuka3-pickplace", "quick", num_trajectories=4, epochs=2, admm_iterations=2, eval_episodes=3,
                 workers=0, patience=5)  # fmt: skip
    result = train(cfg, tmp_path / "pp", progress=False, verbose=False)
    assert len(result.records) == 2 and result.records[0]["trajectories_used"] == 4
    modes = result.evaluation["modes"]
    assert set(modes) == {"free", "holding"}
    assert len(result.evaluation["task_error"]) == 6  # both modes, same 3 states
    # The same policy, the same start: the grasp input (and the heavier arm) change the torques (Fig. 7).
    free, held = np.array(modes["free"]["example_U"]), np.array(modes["holding"]["example_U"])
    assert free.shape == held.shape == (make_task("kuka3-pickplace").T, 3)
    assert not np.allclose(free[0], held[0])


def test_grasp_torque_figure_is_written_for_a_pick_and_place_run_only(tmp_path):
    from smoothpolicy.reporting import plot_grasp_torques

    cfg = preset("kuka3-pickplace", "quick", num_trajectories=2, epochs=1, admm_iterations=1, eval_episodes=1,
                 workers=0, algorithm="bc")  # fmt: skip
    train(cfg, tmp_path / "pp", progress=False, verbose=False)
    png = plot_grasp_torques(tmp_path / "pp", tmp_path / "fig7.png")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    train(tiny(algorithm="bc", eval_episodes=1), tmp_path / "cp", progress=False, verbose=False)
    with pytest.raises(UsageError, match="has no free/holding modes"):
        plot_grasp_torques(tmp_path / "cp", tmp_path / "no.png")


# ------------------------------------------------------------------------------- ADMM coupling (issue 13)
def test_admm_signs_reach_the_hand_computed_fixed_point_of_a_quadratic_toy():
    """Scaled ADMM on min f(x) + g(z) s.t. x = z with f = q/2 (x − a)², g = c/2 (z − b)², using the same
    reference, anchor and dual functions as ``train``: the consensus is (q a + c b) / (q + c)."""
    from smoothpolicy.algorithms.veronica import dual_update, pl_anchor, to_reference

    q, a, c, b, rho = 2.0, np.array([1.0, -3.0]), 0.5, np.array([5.0, 1.0]), 1.0
    z, lam = np.zeros(2), np.zeros(2)
    for _ in range(300):
        r = to_reference(z, lam)  # TO step: argmin f(x) + ρ/2 ||x − r||²
        x = (q * a + rho * r) / (q + rho)
        s = pl_anchor(x, lam)  # PL step: argmin g(z) + ρ/2 ||z − s||²
        z = (c * b + rho * s) / (c + rho)
        lam = dual_update(lam, x, z)
    expected = (q * a + c * b) / (q + c)
    np.testing.assert_allclose(x, expected, atol=1e-9)
    np.testing.assert_allclose(z, expected, atol=1e-9)
    # at the fixed point the scaled dual is the TO's gradient over ρ: q (x − a) + ρ λ = 0
    np.testing.assert_allclose(q * (x - a) + rho * lam, 0.0, atol=1e-9)


@pytest.mark.parametrize("weight", [0.005, 1.0, 4.0])
def test_pl_pull_is_the_closed_form_fraction_without_state_steps(weight):
    """With λ = 0 and no x steps, u_PL = (w π + ρ_u/2 u_TO) / (w + ρ_u/2): the pull is w / (w + ρ_u/2)."""
    from smoothpolicy.algorithms.veronica import pl_pull

    task = make_task("kuka3-reach")
    rng = np.random.default_rng(1)
    N, T = 2, 6
    X = task.sample_initial_states(N, rng)[:, None, :] + 0.01 * rng.normal(size=(N, T + 1, task.nx))
    U = rng.normal(size=(N, T, task.nu)) * 5
    goals = task.sample_goals(N, rng)
    policy = make_policy("mlp", task.obs_dim, task.nu, (16,), normalize=False, generator_seed=0)
    zeros_x, zeros_u = np.zeros_like(X), np.zeros_like(U)
    kw = dict(rho_x=1.0, rho_u=1.0, lr=1e-2, device=torch.device("cpu"))
    _, U_PL, _, _ = pl_update(task, policy, X, U, zeros_x, zeros_u, goals, weight=weight, steps=0, **kw)
    pull = pl_pull(task, policy, X, U, U_PL, goals, torch.device("cpu"))
    assert 0.0 <= pull <= 1.0
    assert pull == pytest.approx(weight / (weight + 0.5), rel=1e-4)
    # with state steps the pull stays a fraction, and at the default weight (1) it is far from inert
    _, U_PL, _, _ = pl_update(task, policy, X, U, zeros_x, zeros_u, goals, weight=weight, steps=20, **kw)
    pull = pl_pull(task, policy, X, U, U_PL, goals, torch.device("cpu"))
    assert 0.0 <= pull <= 1.0
    if weight == 1.0:
        assert pull > 0.1


def test_coupling_off_returns_the_proximal_point_bit_for_bit():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(2)
    X, U = rng.normal(size=(2, 4, task.nx)), rng.normal(size=(2, 3, task.nu))
    lx, lu = rng.normal(size=X.shape), rng.normal(size=U.shape)
    policy = make_policy("mlp", task.obs_dim, task.nu, (8,), normalize=False, generator_seed=0)
    X_PL, U_PL, _, _ = pl_update(task, policy, X, U, lx, lu, task.sample_goals(2, rng), rho_x=1.0, rho_u=1.0,
                                 weight=0.0, steps=10, lr=1e-2, device=torch.device("cpu"))  # fmt: skip
    assert np.array_equal(X_PL, X + lx) and np.array_equal(U_PL, U + lu)


def test_veronica_with_the_coupling_off_is_bc_bit_for_bit(tmp_path):
    off = train(tiny(coupling=0.0, admm_iterations=2), tmp_path / "off", progress=False, verbose=False)
    bc = train(tiny(algorithm="bc", admm_iterations=2), tmp_path / "bc", progress=False, verbose=False)
    for a, b in zip(off.policy.state_dict().values(), bc.policy.state_dict().values()):
        assert torch.equal(a, b)
    assert [r["q_bc"] for r in off.records] == [r["q_bc"] for r in bc.records]
    assert all(r["pl_pull"] == 0.0 and r["to_shift"] == 0.0 for r in off.records)
    assert [r["to_solved"] for r in off.records] == [4, 0]  # the TO is not solved again
    # ... while the default coupling really moves the PL step and then the TO
    on = train(tiny(admm_iterations=2), tmp_path / "on", progress=False, verbose=False)
    assert on.records[0]["pl_pull"] > 0.1
    assert on.records[1]["to_shift"] > 0.0


def test_patience_rule_on_a_hand_made_history():
    from smoothpolicy.algorithms.veronica import patience_update

    history = [3.0, 2.0, 2.5, 1.9, 1.9, 2.1, 1.0]
    best, since, best_at, stopped_at = float("inf"), 0, -1, None
    for i, v in enumerate(history):
        improved, best, since = patience_update(best, since, v)
        best_at = i if improved else best_at
        if since >= 2:
            stopped_at = i
            break
    assert (best_at, stopped_at, best) == (3, 5, 1.9)  # 1.9 again is no improvement; 1.0 is never seen
    assert patience_update(1.0, 0, float("nan")) == (False, 1.0, 1)


def test_the_run_returns_the_policy_of_its_best_held_out_iteration(tmp_path):
    result = train(
        tiny(admm_iterations=3, patience=5, holdout=3), tmp_path / "run", progress=False, verbose=False
    )
    held = [r["q_bc_holdout"] for r in result.records]
    best = int(np.argmin(held))
    assert all(r["best_iteration"] == int(np.argmin(held[: i + 1])) for i, r in enumerate(result.records))
    saved = torch.load(tmp_path / "run" / "policy.pt", weights_only=True)
    last = torch.load(tmp_path / "run" / "policy-last.pt", weights_only=True)
    assert (best == 2) == all(
        torch.equal(saved["state_dict"][k], last["state_dict"][k]) for k in last["state_dict"]
    )
    obs = torch.randn(4, make_task("cartpole-swingup").obs_dim)
    torch.testing.assert_close(load_policy(tmp_path / "run")(obs), result.policy(obs))


# ------------------------------------------------------------------- on-policy relabelling (issue 13)
def test_relabel_visited_is_the_feedback_law_knot_by_knot_against_a_loop():
    from smoothpolicy.algorithms.veronica import relabel_visited

    rng = np.random.default_rng(3)
    N, T, nx, nu, M = 4, 5, 3, 2, 6
    X = rng.normal(size=(N, T + 1, nx))
    U = rng.normal(size=(N, T, nu))
    K = rng.normal(size=(N, T, nu, nx))
    goals = rng.normal(size=(N, 2))
    rows = rng.integers(0, N, size=M)
    V = X[rows, :T] + 0.3 * rng.normal(size=(M, T, nx))
    active = np.array([True, True, False, True])
    lb, ub = np.full(nu, -1.0), np.full(nu, 1.0)
    Xv, Uv, Gv = relabel_visited(V, rows, X, U, K, goals, active, lb, ub)
    expected_x, expected_u, expected_g = [], [], []
    for m in range(M):
        if not active[rows[m]]:
            continue
        for t in range(T):
            expected_x.append(V[m, t])
            expected_u.append(np.clip(U[rows[m], t] - K[rows[m], t] @ (V[m, t] - X[rows[m], t]), lb, ub))
            expected_g.append(goals[rows[m]])
    np.testing.assert_allclose(Xv, np.array(expected_x))
    np.testing.assert_allclose(Uv, np.array(expected_u), atol=1e-12)
    np.testing.assert_allclose(Gv, np.array(expected_g))
    # on the reference itself the label is the reference control
    _, Us, _ = relabel_visited(X[:, :T], np.arange(N), X, U, K, goals, np.ones(N, bool), lb * 9, ub * 9)
    np.testing.assert_allclose(Us, U.reshape(-1, nu))


def test_caps_temporal_trains_on_a_goal_conditioned_task(tmp_path):
    """kuka3-reach's policy sees [x, goal] per row; the augmented points have no successor (NaN rows), and
    the temporal term keeps the goals aligned (the zoo's first kuka3 caps-temporal run crashed on a
    673-vs-1024 row mismatch)."""
    cfg = preset("kuka3-reach", "quick", **{**TINY, "num_trajectories": 3, "holdout": 0, "epochs": 1,
                                              "admm_iterations": 1, "eval_episodes": 0, "on_policy": 0,
                                              "augment": 1, "reg": "caps-temporal", "algorithm": "bc"})  # fmt: skip
    (record,) = train(cfg, tmp_path / "k", progress=False).records
    assert np.isfinite(record["q_bc"]) and record["reg"] > 0


def test_visited_roll_outs_beyond_the_bound_are_no_training_data(monkeypatch):
    """A roll-out whose state leaves |x| ≤ VISIT_STATE_BOUND is returned as NaN (so the loop drops it, as
    it drops a diverged one); the task errors, and so the median, are the roll-outs' own."""
    from smoothpolicy.algorithms import veronica

    task = make_task("cartpole-swingup")
    T, nx = task.T, task.nx
    X = np.zeros((3, T + 1, nx))
    X[1, 5, 2] = 2 * veronica.VISIT_STATE_BOUND  # finite, but far out
    X[2, 7, 0] = np.nan  # diverged
    monkeypatch.setattr(
        veronica, "rollout_controller", lambda *a, **k: {"X": X, "task_error": np.array([1.0, 2.0, np.nan])}
    )
    policy = make_policy("mlp", task.obs_dim, task.nu, hidden=(4,))
    V, err = veronica.visit_states([task], np.zeros(3, int), np.zeros((3, nx)), np.zeros((3, 1)), policy)
    assert np.isfinite(V[0]).all() and np.isnan(V[1]).all() and np.isnan(V[2]).all()
    assert err == 1.5
