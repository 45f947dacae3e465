"""Experts and demonstrations: CLI expert -> demos -> perturb-check, the dataset round trip, and the
clear errors for bad env ids and missing or malformed demonstration files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smoothpolicy.algorithms.experts import default_demo_episodes, perturb_parameters
from smoothpolicy.cli import main
from smoothpolicy.datasets import DemonstrationDataset, save_npz
from smoothpolicy.runio import UsageError

ENV = "InvertedPendulum-v5"


def _dataset(**kw) -> DemonstrationDataset:
    rng = np.random.default_rng(0)
    base = dict(
        observations=rng.normal(size=(7, 4)).astype(np.float32),
        actions=rng.normal(size=(7, 1)).astype(np.float32),
        returns=np.array([3.0, 4.0]),
        lengths=np.array([3, 4]),
        env_id=ENV,
        env_version={"gymnasium": "1.4.0", "mujoco": "x"},
        seed=11,
        source="here",
    )
    base.update(kw)
    return DemonstrationDataset(**base)


def test_demonstrations_round_trip(tmp_path):
    demos = _dataset()
    demos.save(tmp_path / "d.npz")
    back = DemonstrationDataset.load(tmp_path / "d.npz")
    for name in ("observations", "actions", "returns", "lengths"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demos, name))
    assert (back.env_id, back.env_version, back.seed, back.source) == (ENV, demos.env_version, 11, "here")
    eps = back.episodes()
    assert [len(o) for o, _ in eps] == [3, 4]
    np.testing.assert_array_equal(eps[1][1], demos.actions[3:])


def test_malformed_demonstrations_are_refused(tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        DemonstrationDataset.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(UsageError, match="not a readable .npz"):
        DemonstrationDataset.load(tmp_path / "junk.npz")
    save_npz(tmp_path / "other.npz", {"x": np.zeros(3)}, {"kind": "trajectories"})
    with pytest.raises(UsageError, match="expected 'demonstrations'"):
        DemonstrationDataset.load(tmp_path / "other.npz")
    save_npz(
        tmp_path / "partial.npz",
        {"observations": np.zeros((3, 4))},
        {"kind": "demonstrations", "env_id": ENV},
    )
    with pytest.raises(UsageError, match="lacks the arrays"):
        DemonstrationDataset.load(tmp_path / "partial.npz")
    arrays = {
        "observations": np.zeros((5, 4)),
        "actions": np.zeros((5, 1)),
        "returns": np.zeros(2),
        "lengths": np.array([2, 2]),
    }
    save_npz(tmp_path / "lengths.npz", arrays, {"kind": "demonstrations", "env_id": ENV})
    with pytest.raises(UsageError, match="malformed.*sum to the 5 stored steps"):
        DemonstrationDataset.load(tmp_path / "lengths.npz")
    with pytest.raises(UsageError, match="NaN"):
        _dataset(actions=np.full((7, 1), np.nan, dtype=np.float32))


def test_table3_episode_counts():
    assert [
        default_demo_episodes(f"{n}-v5") for n in ("Reacher", "Hopper", "Walker2d", "HalfCheetah", "Ant")
    ] == [
        50,
        6,
        10,
        6,
        15,
    ]


def test_cli_expert_demos_perturb_check(tmp_path, capsys, monkeypatch):
    out = tmp_path / "expert"
    sets = ["--set", "batch_size=500", "--set", "policy_hidden=16", "--set", "value_hidden=16"]
    sets += [
        "--set",
        "eval_every=1",
        "--set",
        "eval_episodes=1",
        "--set",
        "num_envs=2",
        "--set",
        "value_epochs=1",
    ]
    assert main(["expert", "--env", ENV, "--steps", "1000", "--out", str(out), "--no-progress", *sets]) == 0
    assert (out / "policy.pt").is_file() and (out / "config.json").is_file() and (out / "tb").is_dir()
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 2  # 1000 steps = 2 iterations of 500
    data = tmp_path / "demos.npz"
    assert (
        main(["demos", str(out), "--episodes", "3", "--out", str(data), "--seed", "5", "--no-progress"]) == 0
    )
    demos = DemonstrationDataset.load(data)
    assert demos.num_episodes == 3 and demos.env_id == ENV and demos.seed == 5
    assert set(demos.env_version) == {"gymnasium", "mujoco"} and demos.obs_dim == 4 and demos.act_dim == 1
    assert np.abs(demos.actions).max() <= 3.0  # actions as sent to the environment (clipped)
    capsys.readouterr()
    assert (
        main(
            [
                "perturb-check",
                str(out),
                "--noise",
                "0.01,0.5",
                "--episodes",
                "2",
                "--j-trajectories",
                "2",
                "--no-progress",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "noise std" in text and "0.5" in text
    record = json.loads((out / "eval-perturb.json").read_text())
    rows = record["rows"]
    assert [r["noise_std"] for r in rows] == [0.0, 0.01, 0.5]
    assert all(r["J"] > 0 and r["J_raw"] > 0 and np.isfinite(r["return_mean"]) for r in rows)
    assert record["split"] == "test" and rows[0]["reset_seeds"] == [2_000_000, 2_000_001]
    argv = ["perturb-check", str(out), "--noise", "0.01", "--episodes", "2", "--j-trajectories", "2"]
    assert main([*argv, "--split", "val", "--no-progress"]) == 0
    assert "val split" in capsys.readouterr().out
    val = json.loads((out / "eval-val-perturb.json").read_text())
    assert json.loads((out / "eval-perturb.json").read_text()) == record  # the test split's file kept
    assert val["split"] == "val" and val["rows"][0]["reset_seeds"] == [3_000_000, 3_000_001]
    assert val["rows"][0]["j_reset_seeds"] == [3_500_000, 3_500_001]
    assert val["rows"][0]["J"] != rows[0]["J"]  # other resets, other states
    assert main([*argv, "--split", "train", "--no-progress"]) == 2
    assert "--split 'train' is not an evaluation split; accepted: val, test." in capsys.readouterr().err
    assert json.loads((out / "eval-val-perturb.json").read_text()) == val  # nothing overwritten
    assert json.loads((out / "eval-perturb.json").read_text()) == record
    assert record["noise_scale"] == "absolute"
    # noise relative to each tensor's RMS: its own file and header; the absolute files are kept
    assert main([*argv, "--noise-scale", "relative", "--no-progress"]) == 0
    assert "noise/RMS" in capsys.readouterr().out
    rel = json.loads((out / "eval-perturb-relative.json").read_text())
    assert rel["noise_scale"] == "relative" and rel["split"] == "test" and len(rel["rows"]) == 2
    assert rel["rows"][0]["J"] == rows[0]["J"]  # level 0: the same policy on the same states
    assert set(rel["rows"][1]["param_noise_std"]) == {
        "net.0.weight",
        "net.0.bias",
        "net.2.weight",
        "net.2.bias",
    }
    assert json.loads((out / "eval-perturb.json").read_text()) == record
    assert main([*argv, "--noise-scale", "layer", "--no-progress"]) == 2
    assert (
        "--noise-scale 'layer' is not a noise scale; accepted: absolute, relative." in capsys.readouterr().err
    )
    # --j-states: clean scores every level on the unperturbed policy's states, a demonstrations file on its
    # observations; each its own file, the default ones kept; a bad value exits 2 before any roll-out
    assert main([*argv, "--j-states", "clean", "--no-progress"]) == 0
    assert "every level's J on the same" in capsys.readouterr().out
    clean = json.loads((out / "eval-perturb-clean.json").read_text())
    assert clean["j_states"] == "clean" and clean["j_reset_seeds"] == [2_500_000, 2_500_001]
    assert {r["j_states"] for r in clean["rows"]} == {clean["j_state_count"]} == {rows[0]["j_states"]}
    assert len({r["j_states_sha256"] for r in clean["rows"]}) == 1
    assert main([*argv, "--j-states", str(data), "--no-progress"]) == 0
    capsys.readouterr()
    (given,) = out.glob("eval-perturb-states-*.json")
    grec = json.loads(given.read_text())
    assert grec["j_states"] == "given" and grec["j_states_source"] == str(data)
    assert (
        grec["j_state_count"] == len(demos.observations)
        and given.name == f"eval-perturb-states-{grec['j_states_sha256'][:12]}.json"
    )
    before = {f.name: f.read_bytes() for f in out.glob("eval-*.json")}
    _dataset(env_id="Hopper-v5", observations=np.zeros((7, 11), np.float32)).save(tmp_path / "hop.npz")
    for value, message in [
        ("common", "--j-states 'common' is not a state set; accepted: own, clean, or a demonstrations file"),
        (str(tmp_path / "none.npz"), "does not exist"),
        (str(tmp_path / "hop.npz"), f"holds states of Hopper-v5, but the run's environment is {ENV}"),
    ]:
        assert main([*argv, "--j-states", value, "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert {f.name: f.read_bytes() for f in out.glob("eval-*.json")} == before  # nothing written
    assert json.loads((out / "eval-perturb.json").read_text()) == record
    # the Minari export (optional extra `minari`, installed by the test extra): the dataset holds the
    # recorded observations and actions; without the package the option exits 2
    from smoothpolicy.algorithms.experts import minari_available

    argv = ["demos", str(out), "--episodes", "2", "--out", str(tmp_path / "m.npz"), "--seed", "5"]
    if not minari_available():
        assert main([*argv, "--minari-id", "x/y-v0"]) == 2 and "minari" in capsys.readouterr().err
        return
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    assert main([*argv, "--minari-id", "smoothpolicy/test-v0", "--no-progress"]) == 0
    assert "Minari dataset smoothpolicy/test-v0 written" in capsys.readouterr().out
    recorded = DemonstrationDataset.load(tmp_path / "m.npz")
    ds = minari.load_dataset("smoothpolicy/test-v0")
    assert ds.total_episodes == 2 and ds.total_steps == int(recorded.lengths.sum())
    for ep, (obs, act) in zip(ds.iterate_episodes(), recorded.episodes()):
        np.testing.assert_allclose(ep.observations[:-1], obs, atol=1e-6)  # minari keeps the final obs too
        np.testing.assert_array_equal(ep.actions.astype(np.float32), act)


def test_perturb_parameters_changes_mean_network_only():
    import torch

    from smoothpolicy.policies import make_policy

    policy = make_policy("gaussian_mlp", 3, 2, (8,), generator_seed=0)
    noisy = perturb_parameters(policy, 0.1, torch.Generator().manual_seed(0))
    assert not torch.equal(noisy.net.mean_net.net[0].weight, policy.net.mean_net.net[0].weight)
    assert torch.equal(noisy.net.log_std, policy.net.log_std)
    assert torch.equal(noisy.normalizer.mean, policy.normalizer.mean)


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["expert", "--env", "Hopper-v9", "--out", "{tmp}/e"],
            "'Hopper-v9' is not a registered Gymnasium environment",
        ),
        (
            ["train", "gail", "--env", "NoSuchEnv", "--demos", "{tmp}/d.npz", "--out", "{tmp}/g"],
            "not a registered",
        ),
        (
            ["train", "spacil", "--env", ENV, "--demos", "{tmp}/none.npz", "--out", "{tmp}/s"],
            "does not exist",
        ),
        (
            ["train", "gail", "--env", ENV, "--demos", "{tmp}/junk.npz", "--out", "{tmp}/s"],
            "not a readable .npz",
        ),
        (
            [
                "train",
                "gail",
                "--env",
                ENV,
                "--demos",
                "{tmp}/d.npz",
                "--out",
                "{tmp}/s",
                "--set",
                "lambda9=1",
            ],
            "unknown config field",
        ),
        (["demos", "{tmp}/nowhere", "--out", "{tmp}/x.npz"], "does not exist"),
        (["perturb-check", "{tmp}/nowhere", "--noise", "a,b"], "comma-separated numbers"),
        (
            ["perturb-check", "{tmp}/nowhere", "--noise", "0.1", "--j-states", "expert"],
            "--j-states 'expert' is not a state set",
        ),
        (["expert", "--env", ENV, "--out", "{tmp}/e", "--steps", "0"], "--steps must be a positive integer"),
        (
            ["expert", "--env", ENV, "--out", "{tmp}/e", "--steps", "1000", "--iterations", "3"],
            "--steps 1000 and --iterations 3 both set the expert's budget; give one",
        ),
        (
            ["expert", "--env", ENV, "--out", "{tmp}/e", "--steps", "1000", "--set", "iterations=3"],
            "both set the expert's budget",
        ),
    ],
)
def test_cli_errors_are_one_sentence_exit_2(tmp_path, capsys, argv, message):
    _dataset().save(tmp_path / "d.npz")
    (tmp_path / "junk.npz").write_text("junk")
    rc = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_perturb_check_of_a_missing_run_folder_exits_2_and_creates_nothing(tmp_path, capsys):
    missing = tmp_path / "no-such-run"
    assert main(["perturb-check", str(missing), "--noise", "0.01", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(missing) in err and "does not exist" in err
    assert not missing.exists()
