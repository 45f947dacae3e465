"""PPO baseline: SB3 trains on the task's env; policy.pt acts like SB3's deterministic policy; equal samples."""

from __future__ import annotations

import dataclasses
import json
import pickle

import numpy as np
import pytest
import torch

from smoothpolicy import load_policy
from smoothpolicy.algorithms import ppo
from smoothpolicy.cli import main
from smoothpolicy.runio import UsageError
from smoothpolicy.tasks import make_task


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "kuka3-ppo"
    cfg = ppo.PPOConfig(task="kuka3-reach", steps=600, n_envs=2, n_steps=300, batch_size=150, n_epochs=1)
    result = ppo.train(cfg, out, progress=False, verbose=False)
    return out, result


def test_run_folder_and_metrics(ppo_run):
    out, result = ppo_run
    for f in ("config.json", "metrics.jsonl", "policy.pt", "sb3_model.zip", "vecnormalize.pkl"):
        assert (out / f).is_file(), f
    cfg = json.loads((out / "config.json").read_text())
    assert (
        cfg["algorithm"] == "ppo" and cfg["config"]["task"] == "kuka3-reach" and cfg["config"]["steps"] == 600
    )
    recs = [json.loads(ln) for ln in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["timesteps"] for r in recs] == [600]
    assert recs[0]["episodes"] == 2 and recs[0]["ep_cost_mean"] > 0 and recs[0]["ep_task_error_mean"] > 0
    assert result.timesteps == 600 and not result.interrupted


def test_policy_file_acts_like_the_sb3_deterministic_policy(ppo_run):
    from stable_baselines3 import PPO

    out, _ = ppo_run
    model = PPO.load(out / "sb3_model.zip", device="cpu")
    vecnorm = pickle.loads((out / "vecnormalize.pkl").read_bytes())
    policy = load_policy(out)
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(0)
    x = task.sample_initial_states(64, rng) + rng.normal(0, 0.5, (64, task.nx))
    obs = task.observation(x, task.sample_goals(64, rng)).astype(np.float32)
    a, _ = model.predict(vecnorm.normalize_obs(obs), deterministic=True)
    lb, ub = task.control_limits
    expected = lb + (np.clip(a, -1, 1) + 1) * (ub - lb) / 2
    with torch.no_grad():
        got = policy(torch.as_tensor(obs)).numpy()
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-3 * (ub - lb).max() * 1e-2)


def test_evaluate_accepts_the_ppo_run(ppo_run, tmp_path):
    out, _ = ppo_run
    assert main(["evaluate", str(out), "--episodes", "1", "--workers", "0", "--cache", str(tmp_path)]) == 0
    data = json.loads((out / "eval-none.json").read_text())
    assert data["method"] == "PPO" and len(data["episodes"]["cost"]) == 1


def test_matched_steps_is_trajectories_times_horizon_times_iterations(tmp_path, capsys):
    run = tmp_path / "vero"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"task": "kuka3-reach", "num_trajectories": 200}))
    (run / "metrics.jsonl").write_text('{"iteration": 0}\n{"iteration": 1}\n{"iteration": 2}\n')
    steps, details = ppo.matched_steps(run)
    assert steps == 200 * 300 * 3 and details["iterations"] == 3
    (run / "metrics.jsonl").write_text("")
    with pytest.raises(UsageError, match="no metrics.jsonl records"):
        ppo.matched_steps(run)
    assert (
        main(["train", "ppo", "--match-samples", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    )
    assert "has no config.json" in capsys.readouterr().err
    assert main(["train", "ppo", "--out", str(tmp_path / "o")]) == 2
    assert "--task is required" in capsys.readouterr().err
    assert main(["train", "ppo", "--task", "kuka3-reach", "--steps", "0", "--out", str(tmp_path / "o")]) == 2
    assert "steps must be" in capsys.readouterr().err


def test_ctrl_c_still_writes_the_policy(tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    original = PPO.learn

    def interrupted_learn(self, *args, **kwargs):
        original(self, total_timesteps=300, callback=kwargs.get("callback"))  # one rollout, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(PPO, "learn", interrupted_learn)
    cfg = ppo.PPOConfig(
        task="cartpole-swingup", steps=10_000, n_envs=1, n_steps=300, batch_size=100, n_epochs=1
    )
    result = ppo.train(cfg, tmp_path / "run", progress=False, verbose=False)
    assert result.interrupted and result.timesteps == 300
    assert (tmp_path / "run" / "policy.pt").is_file() and (tmp_path / "run" / "sb3_model.zip").is_file()
    load_policy(tmp_path / "run")


# --- presets and --resume ------------------------------------------------------------------------------
def test_presets_are_the_documented_instances_and_an_option_changes_one_field(tmp_path):
    from smoothpolicy.cli import build_parser

    parser = build_parser()

    def cfg(*argv):
        args = parser.parse_args(["train", "ppo", "--task", "cartpole-swingup", "--out", "o", *argv])
        return args.config(args)

    assert ppo.PPO_QUICK == ppo.PPOConfig()  # quick: the defaults (documented in ppo.py)
    assert cfg() == cfg("--preset", "quick") == dataclasses.replace(ppo.PPO_QUICK, task="cartpole-swingup")
    paper = cfg("--preset", "paper")
    assert paper.steps == 3_000_000 and paper == ppo.PPOConfig(task="cartpole-swingup", steps=3_000_000)
    changed = cfg("--preset", "paper", "--n-epochs", "3")
    diff = {k for k, v in changed.to_json().items() if paper.to_json()[k] != v}
    assert diff == {"n_epochs"} and changed.n_epochs == 3
    with pytest.raises(SystemExit):  # argparse's choices: exit 2
        cfg("--preset", "tiny")


# Cart-pole episodes are T = 300 steps: with n_steps = 300 every rollout boundary is an episode end, where a
# checkpoint holds everything the rest of the run depends on (sb3/resume.py).
RESUME_CFG = dict(task="cartpole-swingup", steps=900, n_envs=2, n_steps=300, batch_size=150, n_epochs=2)
RESUME_ARGV = ["--task", "cartpole-swingup", "--steps", "1200", "--n-envs", "2", "--n-steps", "300",
               "--batch-size", "150", "--n-epochs", "2", "--no-progress"]  # fmt: skip


def _interrupt_update(monkeypatch, n):
    from stable_baselines3 import PPO

    calls, original = {"n": 0}, PPO.train

    def train(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(PPO, "train", train)


def _sb3_params(out):
    from stable_baselines3 import PPO

    return PPO.load(out / "sb3_model.zip", device="cpu").policy.state_dict()


def _rows(out):
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k != "time"} for r in rows]


def test_ctrl_c_then_resume_is_the_uninterrupted_run_bit_for_bit(tmp_path, monkeypatch, capsys):
    import smoothpolicy.sb3.resume as resume

    full, cut, control = tmp_path / "full", tmp_path / "cut", tmp_path / "control"
    assert main(["train", "ppo", *RESUME_ARGV, "--out", str(full)]) == 0
    for out in (cut, control):
        _interrupt_update(monkeypatch, 2)  # Ctrl-C in the update after 1200 steps (2 x 600)
        assert main(["train", "ppo", *RESUME_ARGV, "--out", str(out)]) == 130
        monkeypatch.undo()
        assert torch.load(out / "checkpoint.pt", weights_only=True)["num_timesteps"] == 600  # last boundary
        assert [r["timesteps"] for r in _rows(out)] == [600, 1200]  # a record after the checkpoint
    assert "--resume" in capsys.readouterr().err
    assert main(["train", "ppo", *RESUME_ARGV, "--out", str(cut), "--resume"]) == 0
    assert "resumed exactly" in capsys.readouterr().out
    a, b = _sb3_params(full), _sb3_params(cut)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert _rows(cut) == _rows(full)  # the record after the checkpoint replaced, not duplicated
    pa, pb = (torch.load(o / "policy.pt", weights_only=True)["state_dict"] for o in (full, cut))
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    va, vb = (pickle.loads((o / "vecnormalize.pkl").read_bytes()) for o in (full, cut))
    for rms in (lambda v: v.obs_rms, lambda v: v.ret_rms):
        assert all(np.array_equal(getattr(rms(va), k), getattr(rms(vb), k)) for k in ("mean", "var", "count"))
    # the control: the same resume without VecNormalize's statistics put back is another run
    monkeypatch.setattr(resume, "_set_vecnormalize_state", lambda *a, **k: None)
    assert main(["train", "ppo", *RESUME_ARGV, "--out", str(control), "--resume"]) == 0
    c = _sb3_params(control)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_a_mid_episode_resume_continues_with_a_new_episode(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--task", "cartpole-swingup", "--n-envs", "1", "--n-steps", "200", "--batch-size", "100",
            "--n-epochs", "1", "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(["train", "ppo", *argv, "--steps", "200"]) == 0
    assert main(["train", "ppo", *argv, "--steps", "400", "--resume"]) == 0
    assert "a new episode at the resume" in capsys.readouterr().out  # 200 of T = 300: mid-episode
    rows = _rows(out)
    assert [r["timesteps"] for r in rows] == [200, 400] and [r["iteration"] for r in rows] == [1, 2]
    saved = json.loads((out / "config.json").read_text())
    assert saved["config"]["steps"] == 400 and saved["preset"] == "quick"


def _snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    "again, word",
    [
        ([], "already holds a run; pass --resume"),  # a new run into a ppo folder
        (["--resume", "--seed", "1"], "['seed']"),  # another config
        (["--resume", "--steps", "300"], "below the 600 steps"),
    ],
)
def test_a_run_folder_is_refused_with_exit_2_and_not_touched(ppo_run, tmp_path, capsys, again, word):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(ppo_run[0], out)  # a finished kuka3 run of 600 steps (n_envs 2, n_steps 300)
    before = _snapshot(out)
    argv = ["--task", "kuka3-reach", "--steps", "600", "--n-envs", "2", "--n-steps", "300", "--batch-size",
            "150", "--n-epochs", "1", "--no-progress", "--out", str(out)]  # fmt: skip
    capsys.readouterr()
    rc = main(["train", "ppo", *argv, *again])
    err = capsys.readouterr().err
    assert rc == 2 and word in err and err.count(". ") <= 1, err
    assert _snapshot(out) == before


def test_resume_into_another_algorithms_run_exits_2_and_changes_no_byte(tmp_path, capsys):
    from smoothpolicy.runs import config_json

    run = tmp_path / "vero"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(config_json("veronica", {"task": "kuka3-reach"})))
    (run / "metrics.jsonl").write_text('{"iteration": 1}\n')
    torch.save({"iteration": 1}, run / "checkpoint.pt")
    before = _snapshot(run)
    rc = main(["train", "ppo", "--task", "kuka3-reach", "--out", str(run), "--resume", "--no-progress"])
    assert rc == 2 and "holds a veronica run, not ppo" in capsys.readouterr().err
    assert _snapshot(run) == before
