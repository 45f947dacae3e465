"""Policies: networks, normalizer (against numpy), and exact save/load round trips."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smoothpolicy.policies import (
    GaussianMLP,
    ResidualMLP,
    RunningNormalizer,
    load_policy,
    load_policy_file,
    make_policy,
    save_policy,
)


def test_normalizer_matches_numpy_mean_and_std_over_batches():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=(1000, 4)) * np.array([1.0, 10.0, 0.1, 5.0])
    norm = RunningNormalizer(4, clip=None)
    for chunk in np.array_split(data, [10, 11, 400, 777]):
        norm.update(torch.as_tensor(chunk))
    np.testing.assert_allclose(norm.mean.numpy(), data.mean(0), rtol=1e-12)
    np.testing.assert_allclose(norm.var.numpy(), data.var(0), rtol=1e-10)
    out = norm(torch.as_tensor(data)).numpy()
    np.testing.assert_allclose(out, (data - data.mean(0)) / np.sqrt(data.var(0) + 1e-8), rtol=1e-9)
    with pytest.raises(ValueError, match="contains NaN or inf"):
        norm.update(torch.tensor([[np.nan, 0.0, 0.0, 0.0]]))


def test_residual_mlp_skips_from_first_to_third_hidden_layer():
    torch.manual_seed(0)
    net = ResidualMLP(5, 2, width=16)
    with torch.no_grad():  # with the 3rd layer silenced (tanh(0) = 0), only the skip carries h1 forward
        net.fc3.weight.zero_()
        net.fc3.bias.zero_()
    x = torch.randn(4, 5)
    h1 = torch.tanh(net.fc1(x))
    torch.testing.assert_close(net(x), net.out(h1))


def test_gaussian_mlp_distribution_uses_learned_log_std():
    net = GaussianMLP(3, 2, hidden=(8,), log_std_init=-0.5)
    dist = net.distribution(torch.zeros(5, 3))
    torch.testing.assert_close(dist.stddev, torch.full((5, 2), float(np.exp(-0.5))))
    assert any(p is net.log_std for p in net.parameters())


@pytest.mark.parametrize("kind,hidden", [("mlp", (8, 8)), ("residual_mlp", (16,)), ("gaussian_mlp", (8,))])
def test_save_load_round_trips_exactly(tmp_path, kind, hidden):
    policy = make_policy(
        kind, 4, 2, hidden, act_low=[-1, -2], act_high=[1, 2], extra={"task": "t"}, generator_seed=3
    )
    policy.normalizer.update(torch.randn(50, 4) * 3 + 1)
    save_policy(policy, tmp_path / "policy.pt")
    blob = torch.load(tmp_path / "policy.pt", weights_only=True)  # no unpickling of arbitrary objects
    assert set(blob) == {"format", "spec", "state_dict"}
    loaded = load_policy(tmp_path)
    assert loaded.spec == policy.spec
    for (k1, v1), (k2, v2) in zip(policy.state_dict().items(), loaded.state_dict().items()):
        assert k1 == k2 and torch.equal(v1, v2)
    obs = torch.randn(10, 4) * 5
    torch.testing.assert_close(loaded(obs), policy(obs), rtol=0, atol=0)


def test_control_policy_clamps_to_limits_and_accepts_single_observations():
    policy = make_policy("mlp", 3, 2, (4,), normalize=False, act_low=[-0.1, -0.2], act_high=[0.1, 0.2])
    with torch.no_grad():
        policy.net.net[-1].bias.copy_(torch.tensor([5.0, -5.0]))
        policy.net.net[-1].weight.zero_()
    out = policy(torch.zeros(3))
    assert out.shape == (2,)
    torch.testing.assert_close(out, torch.tensor([0.1, -0.2]))


def test_same_seed_gives_same_initial_weights():
    a = make_policy("mlp", 3, 2, (8,), generator_seed=7)
    b = make_policy("mlp", 3, 2, (8,), generator_seed=7)
    c = make_policy("mlp", 3, 2, (8,), generator_seed=8)
    assert all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters()))
    assert not all(torch.equal(x, y) for x, y in zip(a.parameters(), c.parameters()))


def test_bad_policy_files_get_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="has no policy.pt"):
        load_policy(tmp_path)
    (tmp_path / "policy.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="is not a readable smoothpolicy policy"):
        load_policy(tmp_path)
    torch.save({"weights": torch.zeros(1)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="lacks the 'spec' and 'state_dict' entries"):
        load_policy_file(tmp_path / "other.pt")
    with pytest.raises(ValueError, match="activation must be one of"):
        make_policy("mlp", 3, 2, (4,), activation="sigmoidish")
    with pytest.raises(ValueError, match="policy kind must be one of"):
        make_policy("cnn", 3, 2)
