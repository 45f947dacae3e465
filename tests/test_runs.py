"""runs.py: the one owner of run folders — create, refuse, resume, open (every config.json schema)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict

import pytest

from smoothpolicy import __version__, runs
from smoothpolicy.algorithms.ppo import PPOConfig
from smoothpolicy.algorithms.trpo import TRPOConfig, resume_check
from smoothpolicy.algorithms.veronica import VeronicaConfig
from smoothpolicy.cli import main
from smoothpolicy.runio import UsageError

ALGORITHMS = {
    "veronica": VeronicaConfig().to_json(),
    "bc": VeronicaConfig(algorithm="bc").to_json(),
    "ppo": PPOConfig().to_json(),
    "trpo": asdict(TRPOConfig()),
    "gail": {"trpo": asdict(TRPOConfig()), "lambda1": 0.0, "lambda2": 0.0},
    "spacil": {"trpo": asdict(TRPOConfig()), "lambda1": 1.0, "lambda2": 1.0},
}


def _tree(path) -> dict[str, str]:
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in path.rglob("*")
        if p.is_file()
    }


@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
def test_create_open_refuse_and_resume_every_algorithms_folder(tmp_path, algorithm):
    config = ALGORITHMS[algorithm]
    run = runs.RunFolder(tmp_path / "r", algorithm, config, resume=False)
    run.log({"iteration": 1, "loss": 0.5})
    run.log({"iteration": 2, "loss": 0.25})
    run.save_checkpoint({"iteration": 1})
    run.close()
    saved = json.loads((tmp_path / "r" / "config.json").read_text())
    assert set(saved) == {"algorithm", "version", "config"}
    assert saved["algorithm"] == algorithm and saved["version"] == __version__
    rec = runs.open_run(tmp_path / "r")
    assert (rec.algorithm, rec.schema, rec.config) == (algorithm, "current", json.loads(json.dumps(config)))
    assert [m["iteration"] for m in rec.metrics] == [1, 2]
    before = _tree(tmp_path / "r")
    with pytest.raises(UsageError, match=f"already holds a run; pass --resume .*\\(a {algorithm} run\\)"):
        runs.RunFolder(tmp_path / "r", algorithm, config, resume=False)
    other = "trpo" if algorithm != "trpo" else "ppo"
    with pytest.raises(UsageError, match=f"holds a {algorithm} run, not {other}"):
        runs.RunFolder(tmp_path / "r", other, config, resume=True)
    changed = json.loads(json.dumps(config)) | {"seed": 12345}
    with pytest.raises(UsageError, match="config differs .* in \\['seed'\\]"):
        runs.RunFolder(tmp_path / "r", algorithm, changed, resume=True)
    assert _tree(tmp_path / "r") == before  # refusals touch nothing
    again = runs.RunFolder(tmp_path / "r", algorithm, config, resume=True)
    assert again.load_checkpoint() == {"iteration": 1}
    again.truncate_metrics(1)
    assert [m["iteration"] for m in again.metrics()] == [1]
    with pytest.raises(UsageError, match="holds no run to resume from"):
        runs.RunFolder(tmp_path / "empty", algorithm, config, resume=True)


def test_a_resume_may_extend_the_iterations_only():
    a = {"trpo": {"iterations": 2, "seed": 0}, "lambda1": 0.0}
    assert resume_check(a, {"trpo": {"iterations": 5, "seed": 0}, "lambda1": 0.0}) == []
    assert resume_check(a, {"trpo": {"iterations": 5, "seed": 1}, "lambda1": 0.0}) == ["trpo"]


@pytest.mark.parametrize(
    "content, algorithm, schema, task",
    [
        # VERONICA / BC / PPO of earlier versions: the config's fields at the top level, version beside them
        (
            {"task": "kuka3-reach", "algorithm": "veronica", "reg": "sar", "version": "0.1.0"},
            "veronica",
            "flat",
            "kuka3-reach",
        ),
        (
            {"task": "kuka3-reach", "algorithm": "ppo", "steps": 600, "version": "0.1.0"},
            "ppo",
            "flat",
            "kuka3-reach",
        ),
        ({"task": "kuka3-reach"}, "?", "flat", "kuka3-reach"),
        # TRPO / GAIL / SPaCIL of earlier versions: {"algorithm", "config"} without a version
        ({"algorithm": "trpo", "config": {"env_id": "Hopper-v5"}}, "trpo", "nested", None),
        ({"algorithm": "spacil", "config": {"trpo": {"env_id": "Hopper-v5"}}}, "spacil", "nested", None),
        (
            {"algorithm": "bc", "version": "0.1.0", "config": {"task": "kuka3-reach"}},
            "bc",
            "current",
            "kuka3-reach",
        ),
    ],
)
def test_folders_in_every_schema_open(tmp_path, content, algorithm, schema, task):
    (tmp_path / "config.json").write_text(json.dumps(content))
    rec = runs.open_run(tmp_path)
    assert (rec.algorithm, rec.schema, rec.config.get("task")) == (algorithm, schema, task)
    assert "version" not in rec.config
    assert rec.flat_config()["algorithm"] == algorithm


def test_trpo_expert_of_an_old_schema_names_its_environment(tmp_path):
    from smoothpolicy.algorithms.experts import run_env_id

    (tmp_path / "config.json").write_text(
        json.dumps({"algorithm": "trpo", "config": {"env_id": "Hopper-v5"}})
    )
    assert run_env_id(tmp_path) == "Hopper-v5"
    (tmp_path / "config.json").write_text(
        json.dumps(runs.config_json("gail", {"trpo": {"env_id": "Ant-v5"}}))
    )
    assert run_env_id(tmp_path) == "Ant-v5"


def test_eval_file_names_follow_one_rule(tmp_path):
    from smoothpolicy.evaluation import eval_path
    from smoothpolicy.reporting.report import eval_file_name

    assert runs.eval_file_name("model") == "eval-model.json"
    assert runs.eval_file_name("sensor_0.01", "holding") == "eval-holding-sensor_0.01.json"
    assert eval_path(tmp_path, "sensor:0.01", "holding").name == eval_file_name("sensor:0.01", "holding")
    assert eval_path(tmp_path, "mass:-0.25").name == eval_file_name("mass:-0.25") == "eval-mass_-0.25.json"


@pytest.fixture(scope="module")
def veronica_run(tmp_path_factory):
    from smoothpolicy.algorithms.veronica import preset, train

    out = tmp_path_factory.mktemp("v") / "run"
    cfg = preset("cartpole-swingup", "quick", num_trajectories=2, epochs=1, batch_size=128, eval_episodes=1,
                 workers=0, admm_iterations=2, patience=5, solver_max_iter=50)  # fmt: skip
    train(cfg, out, progress=False, verbose=False)
    return out, cfg


def test_train_ppo_into_a_veronica_run_exits_2_and_changes_nothing(veronica_run, capsys):
    out, _ = veronica_run
    before = _tree(out)
    assert (
        main(
            [
                "train",
                "ppo",
                "--task",
                "cartpole-swingup",
                "--steps",
                "300",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "already holds a run; pass --resume" in err and "(a veronica run)" in err and err.count("\n") == 1
    assert _tree(out) == before


def test_a_killed_veronica_run_in_the_old_flat_schema_resumes_to_the_same_policy(veronica_run, tmp_path):
    import torch

    from smoothpolicy.algorithms.veronica import train

    out, cfg = veronica_run

    class Killed(Exception):
        pass

    def kill(iteration, phase):
        if (iteration, phase) == (1, "pl"):
            raise Killed

    old = tmp_path / "old"
    with pytest.raises(Killed):
        train(cfg, old, progress=False, verbose=False, on_phase=kill)
    (old / "config.json").write_text(json.dumps({**cfg.to_json(), "version": "0.1.0"}))  # the flat schema
    assert runs.open_run(old).schema == "flat"
    result = train(cfg, old, resume=True, progress=False, verbose=False)
    assert runs.open_run(old).schema == "current"  # rewritten in the current schema on resume
    assert [r["iteration"] for r in result.records] == [0, 1]
    ref = torch.load(out / "policy.pt", weights_only=True)["state_dict"]
    got = torch.load(old / "policy.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(ref[k], got[k]) for k in ref)


def test_config_changes_names_nested_fields_and_reads_a_missing_field_as_its_default():
    import dataclasses

    from smoothpolicy.algorithms.gail import GAILConfig
    from smoothpolicy.config import field_defaults

    now = GAILConfig(demos="d.npz", lambda1=0.1, trpo=TRPOConfig(env_id="Hopper-v5", batch_size=5000))
    defaults = field_defaults(GAILConfig)
    assert defaults["trpo"] == json.loads(json.dumps(asdict(TRPOConfig())))  # nested: its own defaults
    assert defaults["lambda1"] == GAILConfig.__dataclass_fields__["lambda1"].default
    now_json = runs.config_dict(now)
    assert now_json == json.loads(json.dumps(asdict(now)))  # what gail.train writes into config.json
    saved = json.loads(json.dumps(now_json))
    saved["trpo"]["batch_size"] = 2000
    saved["lambda1"] = 0.0
    del saved["trpo"]["max_kl"]  # an older folder without the field: its default, as now -> no change
    saved["removed_field"] = 1  # a field the config no longer has is not compared
    got = runs.config_changes(saved, now_json, defaults=defaults)
    assert [(c.name, c.saved, c.now, c.recorded) for c in got] == [
        ("lambda1", 0.0, 0.1, True),
        ("trpo.batch_size", 2000, 5000, True),
    ]
    del saved["trpo"]["seed"]
    seed7 = dataclasses.replace(now, trpo=dataclasses.replace(now.trpo, seed=7))
    changed = runs.config_changes(saved, runs.config_dict(seed7), defaults=defaults)
    assert ("trpo.seed", 0, 7, False) in [(c.name, c.saved, c.now, c.recorded) for c in changed]
    assert runs.config_changes(saved, now_json, defaults=defaults, ignore=("lambda1", "trpo")) == []
