"""reproduce's PPO steps are resumable (`train ppo --resume`) and done means finished: a Ctrl-C writes
``policy.pt`` too, yet the interrupted step has no record, is not done, and the rerun continues it from its
checkpoint (in the step's own child process) to the uninterrupted run's result, bit for bit."""

from __future__ import annotations

import json
import re

import torch

from smoothpolicy.commands import answer
from smoothpolicy.reproduce import plan, registry, runner
from smoothpolicy.reproduce.calls import TrainPPO, call_from_json
from smoothpolicy.reproduce.process import step_file
from smoothpolicy.reproduce.spec import Experiment, ExperimentSpec, Run

# Cart-pole episodes are T = 300 steps: with n_steps = 300 every rollout boundary is an episode end, where a
# resumed PPO run is the uninterrupted one bit for bit (algorithms/ppo.py); 2 x 300 steps per rollout.
FIELDS = (("task", "cartpole-swingup"), ("steps", 1200), ("n_envs", 2), ("n_steps", 300),
          ("batch_size", 150), ("n_epochs", 2))  # fmt: skip


def test_the_registry_s_ppo_step_is_resumable():
    p = plan("veronica-ppo", "quick")
    (ppo,) = [s for s in p.steps if s.kind == "train" and isinstance(s.call, TrainPPO)]
    assert ppo.resumable and "--resume" not in ppo.argv  # planned without it; passed when a checkpoint exists
    assert TrainPPO(match_samples="x", resume=True).argv()[-1] == "--resume"


def _interrupted(work):
    """``work()`` with a Ctrl-C in PPO's second update (after 1200 steps; the checkpoint is the 600-step
    boundary), PPO's update restored afterwards."""
    from stable_baselines3 import PPO

    calls, original = {"n": 0}, PPO.train

    def train(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    PPO.train = train
    try:
        return work()
    finally:
        PPO.train = original


def _params(out):
    from stable_baselines3 import PPO

    return PPO.load(out / "sb3_model.zip", device="cpu").policy.state_dict()


def test_an_interrupted_ppo_step_is_not_done_and_resumes_to_the_uninterrupted_run(tmp_path, monkeypatch):
    spec = ExperimentSpec(runs=(Run(name="cp-ppo", call=TrainPPO(fields=FIELDS), label="PPO"),))
    monkeypatch.setitem(
        registry.EXPERIMENTS, "test-ppo", Experiment("test-ppo", "PPO", "-", (("quick", spec),))
    )
    monkeypatch.setattr(
        "smoothpolicy.reproduce.summary.write_summary", lambda p, **k: p.report_dir / "report.md"
    )
    p = plan("test-ppo", "quick", runs_root=tmp_path / "runs", reports_root=tmp_path / "rep")
    (step,) = p.steps
    assert step.resumable

    # 1. the step's child gets Ctrl-C (here: the call run in this process, as the child runs it)
    with monkeypatch.context() as m:
        m.setattr(runner, "_run_child", lambda call, log: _interrupted(lambda: answer(call.name, call.run)))
        lines: list[str] = []
        assert runner.execute(p, command="x", echo=lines.append) == 130
    assert (step.path / "policy.pt").is_file() and (step.path / "checkpoint.pt").is_file()
    assert not step.record.exists() and not runner.is_done(step)  # policy.pt is there, the step is not done
    assert re.search(r"\[1/1\] train +resume +smoothpolicy train ppo ", runner.describe(p))  # --dry-run

    # 2. the rerun (the real child process) continues it from the checkpoint
    lines.clear()
    assert runner.execute(p, command="x", echo=lines.append) == 0, "\n".join(lines)
    assert any("running (resuming)" in line for line in lines)
    assert call_from_json(json.loads(step_file(step.log).read_text())["call"]).resume
    rec = json.loads(step.record.read_text())
    assert rec["resumed"] and "--resume" in rec["argv"] and runner.is_done(step)

    # 3. bit for bit the run of the same command without the interruption
    from smoothpolicy.cli import main

    full = tmp_path / "full"
    argv = list(step.argv)
    argv[argv.index("--out") + 1] = str(full)
    assert main(argv) == 0
    a, b = _params(full), _params(step.path)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    pa, pb = (torch.load(o / "policy.pt", weights_only=True)["state_dict"] for o in (full, step.path))
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
