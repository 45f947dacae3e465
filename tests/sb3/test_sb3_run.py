"""`smoothpolicy train sb3-ppo|sb3-sac`: the run folder, its policy.pt against SB3's predict, export, evaluate."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from smoothpolicy.cli import main
from smoothpolicy.policies import lipschitz_bound, load_policy
from smoothpolicy.sb3 import SmoothPPO, SmoothSAC


@pytest.mark.parametrize(
    "algo, reg, extra",
    [
        ("sb3-ppo", "lcp", ["--n-steps", "64", "--batch-size", "32"]),
        ("sb3-sac", "caps-spatial", ["--learning-starts", "50", "--spectral-norm", "true"]),
    ],
)
def test_cli_run_folder_policy_matches_sb3_and_exports(tmp_path, algo, reg, extra):
    out = tmp_path / algo
    rc = main(["train", algo, "--env", "Pendulum-v1", "--reg", reg, "--coef", "0.1", "--temporal-coef", "0.1",
               "--steps", "128", "--hidden", "16,16", "--eval-episodes", "2", "--no-progress", "--out", str(out),
               *extra])  # fmt: skip
    assert rc == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["algorithm"] == algo and saved["config"]["reg"] == reg and "task" not in saved["config"]
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert records and records[-1]["smoothness"] > 0
    model = (SmoothPPO if algo == "sb3-ppo" else SmoothSAC).load(out / "sb3_model.zip")
    assert model.smoothness.kind == reg and model.smoothness_coef == 0.1
    policy = load_policy(out)
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 3)).astype(np.float32) * np.array(
        [1, 1, 8], np.float32
    )
    want, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(policy(obs), want, rtol=1e-5, atol=1e-5)
    jac = torch.func.vmap(torch.func.jacrev(policy.unclamped))(torch.as_tensor(obs))
    assert float(torch.linalg.matrix_norm(jac.detach(), 2).max()) <= lipschitz_bound(policy)
    if "--spectral-norm" in extra:  # each layer W/σ̂ has norm <= 1 + 5e-3; tanh is 1-Lipschitz; bounds [-2, 2]
        assert lipschitz_bound(policy) <= 2.0 * (1 + 5e-3) ** 3
    ev = json.loads((out / "eval-final.json").read_text())
    assert ev["split"] == "test" and len(ev["episodes"]["return"]) == 2
    assert ev["lipschitz_bound"] == pytest.approx(lipschitz_bound(policy), rel=1e-12)
    import gymnasium as gym

    env = gym.make("Pendulum-v1")  # the first test episode by hand
    o, _ = env.reset(seed=ev["seed"])
    total, done, acts = 0.0, False, []
    while not done:
        a = policy(o.astype(np.float32))
        acts.append(a)
        o, r, term, trunc, _ = env.step(a)
        total, done = total + float(r), term or trunc
    assert ev["episodes"]["return"][0] == pytest.approx(total, rel=1e-6)
    assert ev["episodes"]["action_tv"][0] == pytest.approx(
        float(np.abs(np.diff(np.array(acts), axis=0)).mean()), rel=1e-6
    )
    onnx = tmp_path / "p.onnx"
    assert (
        main(["export", str(out), "--format", "onnx", "--out", str(onnx), "--episodes", "1", "--steps", "2"])
        == 0
    )
    assert onnx.stat().st_size > 0


def test_a_task_env_run_names_its_task_for_evaluate(tmp_path):
    from smoothpolicy.evaluation import load_run

    out = tmp_path / "cp"
    rc = main(["train", "sb3-sac", "--env", "smoothpolicy/CartpoleSwingup-v0", "--steps", "60", "--learning-starts",
               "30", "--hidden", "8", "--eval-episodes", "0", "--no-progress", "--out", str(out)])  # fmt: skip
    assert rc == 0
    info = load_run(out)
    assert info.task.name == "cartpole-swingup"


@pytest.mark.parametrize(
    "args, word",
    [
        (["--env", "CartPole-v1"], "Box"),
        (["--env", "NoSuchEnv-v9"], "NoSuchEnv"),
        (["--reg", "bogus"], "reg"),
        (["--coef", "-1"], "coef"),
    ],
)
def test_bad_input_exits_2_before_any_work(tmp_path, capsys, args, word):
    out = tmp_path / "bad"
    assert main(["train", "sb3-ppo", "--steps", "10", "--no-progress", "--out", str(out), *args]) == 2
    assert word in capsys.readouterr().err and not out.exists()


# --- --resume ------------------------------------------------------------------------------------------
# Pendulum-v1 episodes are 200 steps; with n_steps = 200 every PPO rollout starts right after an episode ended,
# the point where a checkpoint holds everything the rest of the run depends on (sb3/resume.py).
PPO_RESUME = ["--n-steps", "200", "--batch-size", "50"]
SAC_RESUME = ["--learning-starts", "50", "--batch-size", "32"]
COMMON = ["--env", "Pendulum-v1", "--hidden", "16,16", "--reg", "lcp", "--coef", "0.1", "--spectral-norm", "true",
          "--eval-episodes", "0", "--no-progress"]  # fmt: skip


def _train(algo, out, steps, extra, *more):
    return main(["train", algo, *COMMON, *extra, "--steps", str(steps), "--out", str(out), *more])


def _params(out, algo):
    model = (SmoothPPO if algo == "sb3-ppo" else SmoothSAC).load(out / "sb3_model.zip")
    return model, model.policy.state_dict()


def _bitwise(a, b) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _metrics(out):
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k != "time"} for r in rows]


class _Crash(Exception):
    pass


def _crash_on_update(monkeypatch, cls, n, exc):
    calls = {"n": 0}
    original = cls.train

    def train(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            raise exc
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cls, "train", train)


def test_ppo_crash_then_resume_is_the_uninterrupted_run_bit_for_bit(tmp_path, monkeypatch, capsys):
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert _train("sb3-ppo", full, 800, PPO_RESUME) == 0
    _crash_on_update(monkeypatch, SmoothPPO, 3, _Crash())  # dies in the update after 600 steps
    with pytest.raises(_Crash):
        _train("sb3-ppo", cut, 800, PPO_RESUME)
    monkeypatch.undo()
    assert (
        torch.load(cut / "checkpoint.pt", weights_only=True)["num_timesteps"] == 400
    )  # the last rollout start
    assert len(_metrics(cut)) > 25  # records up to 600 steps were written after that checkpoint
    capsys.readouterr()
    assert _train("sb3-ppo", cut, 800, PPO_RESUME, "--resume") == 0
    assert "resumed exactly" in capsys.readouterr().out
    (a, pa), (b, pb) = _params(full, "sb3-ppo"), _params(cut, "sb3-ppo")
    assert _bitwise(pa, pb) and (a.num_timesteps, a._n_updates) == (b.num_timesteps, b._n_updates) == (
        800,
        40,
    )
    assert _metrics(cut) == _metrics(full)  # the records after the checkpoint replaced, not duplicated
    assert torch.equal(torch.load(full / "policy.pt", weights_only=True)["state_dict"]["net.net.0.weight"],
                       torch.load(cut / "policy.pt", weights_only=True)["state_dict"]["net.net.0.weight"])  # fmt: skip


def test_sac_shorter_run_then_resume_is_the_longer_run_bit_for_bit(tmp_path, monkeypatch):
    import smoothpolicy.sb3.resume as resume

    full, short, plain = tmp_path / "full", tmp_path / "short", tmp_path / "plain"
    assert _train("sb3-sac", full, 400, SAC_RESUME) == 0
    for out in (short, plain):
        assert _train("sb3-sac", out, 200, SAC_RESUME) == 0
    saved = torch.load(short / "checkpoint.pt", weights_only=True)
    assert saved["replay"]["observations"].shape[0] == saved["replay_pos"] == 200
    assert _train("sb3-sac", short, 400, SAC_RESUME, "--resume") == 0
    (a, pa), (b, pb) = _params(full, "sb3-sac"), _params(short, "sb3-sac")
    assert _bitwise(pa, pb) and a._n_updates == b._n_updates == 350
    # the control: SB3's load + learn(reset_num_timesteps=False) alone (RNG re-seeded, replay buffer empty)
    monkeypatch.setattr(resume, "restore_training_state", lambda model, state, recorder: None)
    assert _train("sb3-sac", plain, 400, SAC_RESUME, "--resume") == 0
    assert not _bitwise(pa, _params(plain, "sb3-sac")[1])


def test_ctrl_c_saves_and_a_mid_episode_resume_finishes_the_run(tmp_path, monkeypatch, capsys):
    out = tmp_path / "cc"
    extra = ["--n-steps", "64", "--batch-size", "32"]
    _crash_on_update(monkeypatch, SmoothPPO, 2, KeyboardInterrupt())  # Ctrl-C in the update after 128 steps
    assert _train("sb3-ppo", out, 256, extra) == 130
    monkeypatch.undo()
    assert "continue with --resume" in capsys.readouterr().err
    assert {"checkpoint.pt", "policy.pt", "sb3_model.zip"} <= {p.name for p in out.iterdir()}
    assert torch.load(out / "checkpoint.pt", weights_only=True)["num_timesteps"] == 128
    assert _train("sb3-ppo", out, 256, extra, "--resume") == 0
    assert "a new episode at the resume" in capsys.readouterr().out  # 128 is mid-episode: not exact
    model, _ = _params(out, "sb3-ppo")
    assert (
        model.num_timesteps == 256 and model._n_updates == 3 * 10
    )  # PPO updates 1, 3, 4 (2 ran into Ctrl-C)
    steps = [r["timesteps"] for r in _metrics(out)]
    assert steps == sorted(set(steps)) and steps[-1] == 255
    saved = json.loads((out / "config.json").read_text())
    assert saved["config"]["steps"] == 256


@pytest.mark.parametrize(
    "first, again, word",
    [
        ("sb3-sac", ["--coef", "0.1"], "holds a sb3-sac run, not sb3-ppo"),
        ("sb3-ppo", ["--coef", "0.2"], "['coef']"),
        ("sb3-ppo", ["--coef", "0.1", "--spectral-norm", "false"], "['spectral_norm']"),
        (None, ["--coef", "0.1"], "no run to resume"),
        ("sb3-ppo", ["--coef", "0.1", "--steps", "16"], "below the 32 steps"),
    ],
)
def test_resume_refuses_another_algorithm_or_config_with_exit_2(tmp_path, capsys, first, again, word):
    out = tmp_path / "run"
    common = ["--env", "Pendulum-v1", "--hidden", "8", "--reg", "lcp", "--eval-episodes", "0", "--no-progress",
              "--n-steps", "32", "--batch-size", "32", "--learning-starts", "16", "--spectral-norm", "true"]  # fmt: skip
    if first:
        assert main(["train", first, *common, "--coef", "0.1", "--steps", "32", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()} if out.exists() else None
    capsys.readouterr()
    rc = main(["train", "sb3-ppo", *common, "--steps", "64", "--out", str(out), "--resume", *again])
    err = capsys.readouterr().err
    assert rc == 2 and word in err and err.count(". ") <= 1, err
    after = {p.name: p.read_bytes() for p in out.iterdir()} if out.exists() else None
    assert after == before  # nothing touched


# --- --preset --------------------------------------------------------------------------------------------
def _cfg(algo, *argv):
    from smoothpolicy.cli import build_parser

    args = build_parser().parse_args(["train", algo, "--out", "o", *argv])
    return args.config(args)


@pytest.mark.parametrize("algo", ["sb3-ppo", "sb3-sac"])
def test_quick_is_sb3s_defaults_and_an_option_changes_exactly_its_field(algo):
    from smoothpolicy.sb3.run import SB3_QUICK, SB3Config

    quick = _cfg(algo, "--preset", "quick")
    assert quick == _cfg(algo) == SB3_QUICK[algo] == SB3Config(algorithm=algo)
    assert quick.learning_rate == 3e-4  # SB3's PPO and SAC default
    changed = _cfg(algo, "--learning-rate", "0.002")
    assert {k for k, v in changed.to_json().items() if quick.to_json()[k] != v} == {"learning_rate"}


def test_zoo_is_rl_baselines3_zoos_pendulum_sac_row_and_other_rows_are_refused(tmp_path, capsys):
    from smoothpolicy.sb3.run import SB3_ZOO

    zoo = _cfg("sb3-sac", "--preset", "zoo")
    assert zoo == SB3_ZOO[("sb3-sac", "Pendulum-v1")]
    # hyperparams/sac.yml: "Pendulum-v1: n_timesteps: 20000, learning_rate: 1e-3"; the rest SB3's defaults
    assert (zoo.env, zoo.steps, zoo.learning_rate) == ("Pendulum-v1", 20_000, 1e-3)
    assert {k for k, v in zoo.to_json().items() if _cfg("sb3-sac").to_json()[k] != v} == {
        "steps",
        "learning_rate",
    }
    assert _cfg("sb3-sac", "--preset", "zoo", "--steps", "500").steps == 500
    out = tmp_path / "r"
    assert main(["train", "sb3-sac", "--preset", "zoo", "--env", "Hopper-v5", "--out", str(out)]) == 2
    assert "no rl-baselines3-zoo row for sb3-sac on Hopper-v5" in capsys.readouterr().err and not out.exists()
    assert main(["train", "sb3-ppo", "--preset", "zoo", "--env", "Hopper-v5", "--out", str(out)]) == 2
    assert "no rl-baselines3-zoo row for sb3-ppo on Hopper-v5" in capsys.readouterr().err and not out.exists()


def test_zoo_ppo_is_rl_baselines3_zoos_pendulum_row():
    from smoothpolicy.sb3.run import SB3_ZOO

    zoo = _cfg("sb3-ppo", "--preset", "zoo")
    assert zoo == SB3_ZOO[("sb3-ppo", "Pendulum-v1")]
    # hyperparams/ppo.yml, Pendulum-v1: n_envs 4, n_timesteps 1e5, n_steps 1024, gae_lambda 0.95, gamma 0.9,
    # n_epochs 10, ent_coef 0.0, learning_rate 1e-3, clip_range 0.2, use_sde True, sde_sample_freq 4 (gae_lambda,
    # n_epochs, ent_coef, clip_range: SB3's defaults, which SB3Config does not change)
    want = {"steps": 100_000, "n_envs": 4, "n_steps": 1024, "gamma": 0.9, "learning_rate": 1e-3, "use_sde": True,
            "sde_sample_freq": 4}  # fmt: skip
    quick = _cfg("sb3-ppo").to_json()
    assert {k: v for k, v in zoo.to_json().items() if quick[k] != v} == want


def test_n_envs_gsde_and_gamma_train_exactly_sb3s_ppo(tmp_path):
    """`--n-envs 2 --use-sde true --sde-sample-freq 4 --gamma 0.9` at coefficient 0 is SB3's PPO on a
    DummyVecEnv of two Monitor-wrapped copies, bit for bit."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    out = tmp_path / "ppo"
    rc = main(["train", "sb3-ppo", "--env", "Pendulum-v1", "--hidden", "8", "--n-envs", "2", "--use-sde", "true",
               "--sde-sample-freq", "4", "--gamma", "0.9", "--n-steps", "32", "--batch-size", "32", "--steps", "192",
               "--eval-episodes", "0", "--no-progress", "--seed", "3", "--out", str(out)])  # fmt: skip
    assert rc == 0
    ours, params = _params(out, "sb3-ppo")
    assert (ours.n_envs, ours.use_sde, ours.sde_sample_freq, ours.gamma) == (2, True, 4, 0.9)
    venv = DummyVecEnv([lambda: Monitor(gym.make("Pendulum-v1")) for _ in range(2)])
    ref = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, gamma=0.9, use_sde=True, sde_sample_freq=4, seed=3,
              device="cpu", policy_kwargs=dict(net_arch=[8]))  # fmt: skip
    ref.learn(192)
    assert ref.num_timesteps == ours.num_timesteps == 192
    assert _bitwise(ref.policy.state_dict(), params)
    # a record where the step count (2 per step) first reaches each multiple of 192 // 50 = 3: 4, 6, 10, 12, ...
    steps = [r["timesteps"] for r in _metrics(out)]
    assert steps == sorted({2 * -(-3 * k // 2) for k in range(1, 65)}) and steps[:4] == [4, 6, 10, 12]


def test_a_two_copy_ppo_run_resumes_bit_for_bit(tmp_path, capsys):
    extra = ["--n-envs", "2", "--n-steps", "40", "--batch-size", "40", "--use-sde", "true", "--gamma", "0.9"]
    full, short = tmp_path / "full", tmp_path / "short"
    assert _train("sb3-ppo", full, 560, extra) == 0
    assert _train("sb3-ppo", short, 400, extra) == 0  # 200 steps per copy: both episodes just ended
    capsys.readouterr()
    assert _train("sb3-ppo", short, 560, extra, "--resume") == 0
    assert "resumed exactly" in capsys.readouterr().out
    (a, pa), (b, pb) = _params(full, "sb3-ppo"), _params(short, "sb3-ppo")
    assert a.num_timesteps == b.num_timesteps == 560 and _bitwise(pa, pb)
    steps = [r["timesteps"] for r in _metrics(short)]  # spacing: --steps // 50 of each call (400, then 560)
    assert steps == sorted(set(steps)) and 560 - 560 // 50 < steps[-1] <= 560


@pytest.mark.parametrize(
    "args, word",
    [(["--n-envs", "0"], "n_envs"), (["--gamma", "1.5"], "gamma"), (["--sde-sample-freq", "0"], "sde_sample_freq"),
     (["--use-sde", "maybe"], "use_sde")],
)  # fmt: skip
def test_bad_vector_or_gsde_settings_exit_2(tmp_path, capsys, args, word):
    out = tmp_path / "bad"
    assert main(["train", "sb3-ppo", "--steps", "10", "--no-progress", "--out", str(out), *args]) == 2
    assert word in capsys.readouterr().err and not out.exists()


def test_the_learning_rate_reaches_sb3_and_the_preset_is_recorded(tmp_path):
    out = tmp_path / "sac"
    assert (
        _train(
            "sb3-sac", out, 64, ["--learning-starts", "32", "--learning-rate", "0.002"], "--preset", "quick"
        )
        == 0
    )
    model, _ = _params(out, "sb3-sac")
    assert model.actor.optimizer.param_groups[0]["lr"] == 0.002
    assert json.loads((out / "config.json").read_text())["preset"] == "quick"


def test_a_run_written_before_learning_rate_existed_resumes(tmp_path):
    out = tmp_path / "old"
    assert _train("sb3-ppo", out, 64, ["--n-steps", "32", "--batch-size", "32"]) == 0
    data = json.loads((out / "config.json").read_text())
    del data["config"]["learning_rate"]  # as config.json was written before the field
    (out / "config.json").write_text(json.dumps(data))
    assert _train("sb3-ppo", out, 96, ["--n-steps", "32", "--batch-size", "32"], "--resume") == 0
    assert _params(out, "sb3-ppo")[0].num_timesteps == 96
    assert _train("sb3-ppo", out, 128, ["--n-steps", "32", "--batch-size", "32", "--learning-rate", "1e-3"],
                  "--resume") == 2  # fmt: skip
