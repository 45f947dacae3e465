"""`smoothpolicy trajopt` and TrajectoryDataset: the file, its validation, clear errors (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smoothpolicy import __version__
from smoothpolicy.cli import main
from smoothpolicy.datasets import TrajectoryDataset, save_npz
from smoothpolicy.runio import UsageError
from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import solve_many


@pytest.fixture(scope="module")
def kuka3_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("trajopt") / "data" / "kuka3.npz"
    assert (
        main(
            [
                "trajopt",
                "--task",
                "kuka3-reach",
                "--num",
                "3",
                "--seed",
                "4",
                "--out",
                str(out),
                "--workers",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    return out


def test_cli_writes_a_validated_dataset(kuka3_file, capsys):
    task = make_task("kuka3-reach")
    data = TrajectoryDataset.load(kuka3_file, task)
    assert data.task == "kuka3-reach" and data.seed == 4 and data.version == __version__
    assert data.solver["solver"] == "crocoddyl.SolverBoxFDDP" and data.solver["max_iter"] == 300
    assert data.X.shape == (3, 301, 6) and data.U.shape == (3, 300, 3)
    assert data.goals.shape == (3, 3) and data.x0.shape == (3, 6)
    assert list(data.status) == ["converged"] * 3 and data.converged.all()
    # the same seed draws the same problems; the arrays are the solver's
    rng = np.random.default_rng(4)
    x0s, goals = task.sample_initial_states(3, rng), task.sample_goals(3, rng)
    np.testing.assert_array_equal(data.x0, x0s)
    np.testing.assert_array_equal(data.goals, goals)
    res = solve_many(task, x0s, goals, workers=1)
    np.testing.assert_array_equal(data.X, res.X)
    np.testing.assert_array_equal(data.U, res.U)
    # a plain numpy load without pickles works
    with np.load(kuka3_file, allow_pickle=False) as raw:
        assert {"X", "U", "goals", "costs", "status", "x0"} <= set(raw.files)
        meta = json.loads(str(raw["__meta__"]))
    assert meta["kind"] == "trajectories" and meta["task"] == "kuka3-reach"


def test_loading_against_another_task_is_refused(kuka3_file):
    with pytest.raises(UsageError, match="holds trajectories of task 'kuka3-reach'; expected 'kuka7-reach'"):
        TrajectoryDataset.load(kuka3_file, "kuka7-reach")
    with pytest.raises(UsageError, match="expected 'kuka3-reach\\+mismatch'"):
        TrajectoryDataset.load(kuka3_file, make_task("kuka3-reach", mismatch=True))


def test_shape_and_kind_mismatches_are_refused(kuka3_file, tmp_path):
    data = TrajectoryDataset.load(kuka3_file)
    short = tmp_path / "short.npz"
    arrays = {
        "X": data.X[:, :201],
        "U": data.U[:, :200],
        "goals": data.goals,
        "x0": data.x0,
        "costs": data.costs,
        "status": data.status,
        "iterations": data.iterations,
    }
    save_npz(short, arrays, {"kind": "trajectories", "task": "kuka3-reach"})
    with pytest.raises(
        UsageError, match=r"array X has per-trajectory shape \(201, 6\); task 'kuka3-reach' needs \(301, 6\)"
    ):
        TrajectoryDataset.load(short)
    other = tmp_path / "demos.npz"
    save_npz(other, arrays, {"kind": "demonstrations"})
    with pytest.raises(UsageError, match="holds kind 'demonstrations'; expected 'trajectories'"):
        TrajectoryDataset.load(other)
    unknown = tmp_path / "unknown.npz"
    save_npz(unknown, arrays, {"kind": "trajectories", "task": "kuka9-reach"})
    with pytest.raises(UsageError, match="'kuka9-reach' is not registered"):
        TrajectoryDataset.load(unknown)


def test_missing_and_unreadable_files_are_refused(tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        TrajectoryDataset.load(tmp_path / "nope.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(UsageError, match="is not a readable .npz file"):
        TrajectoryDataset.load(junk)


def test_dataset_validates_its_arrays():
    X = np.zeros((2, 11, 6))
    U = np.zeros((2, 10, 3))
    kw = dict(
        task="kuka3-reach",
        goals=np.zeros((2, 3)),
        x0=np.zeros((2, 6)),
        costs=np.zeros(2),
        iterations=np.zeros(2, dtype=int),
        seed=0,
        solver={},
        version="0",
    )
    TrajectoryDataset(X=X, U=U, status=np.array(["converged", "diverged"]), **kw)
    with pytest.raises(UsageError, match="status values \\['exploded'\\]"):
        TrajectoryDataset(X=X, U=U, status=np.array(["converged", "exploded"]), **kw)
    Xn = X.copy()
    Xn[0, 3, 0] = np.nan
    with pytest.raises(UsageError, match="not marked diverged contain NaN"):
        TrajectoryDataset(X=Xn, U=U, status=np.array(["converged", "diverged"]), **kw)


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["--task", "kuka9-reach", "--num", "3"],
            "--task 'kuka9-reach' is not a registered task; accepted: cartpole-swingup, hopper-hop, kuka3-pickplace",
        ),
        (["--task", "kuka3-reach", "--num", "0"], "--num 0 must be a positive number of trajectories"),
        (
            ["--task", "kuka3-reach", "--num", "2", "--backend", "dask"],
            "--backend 'dask' is not known; accepted: 'local', 'ray'",
        ),
        (["--task", "kuka3-reach", "--num", "2", "--workers", "-1"], "--workers -1 must be >= 0"),
    ],
)
def test_cli_bad_arguments_exit_2_with_one_clear_sentence(argv, message, tmp_path, capsys):
    out = tmp_path / "x.npz"
    assert main(["trajopt", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("smoothpolicy trajopt: error: ")
    assert not out.exists()


def test_cli_bad_output_paths_exit_2(tmp_path, capsys):
    assert main(["trajopt", "--task", "kuka3-reach", "--num", "1", "--out", str(tmp_path)]) == 2
    assert "must be a .npz file path" in capsys.readouterr().err
    folder = tmp_path / "d.npz"
    folder.mkdir()
    assert main(["trajopt", "--task", "kuka3-reach", "--num", "1", "--out", str(folder)]) == 2
    assert "is a folder" in capsys.readouterr().err
