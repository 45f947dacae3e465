"""`reproduce smoothness-zoo` (issue 16 item 3): what it would run, and its report from hand-made results."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from smoothpolicy import cli
from smoothpolicy.policies import make_policy, save_policy
from smoothpolicy.reporting import sci
from smoothpolicy.reproduce import plan
from smoothpolicy.reproduce.summary import render_table, zoo_numbers
from smoothpolicy.smoothness import KINDS


def _write(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))


def test_the_zoo_plans_every_method_and_a_dry_run_writes_nothing(tmp_path, capsys):
    p = plan("smoothness-zoo", "quick", runs_root=tmp_path / "r", reports_root=tmp_path / "rep")
    trains = [s for s in p.steps if s.kind == "train"]
    assert p.seeds == (0, 1, 2) and len(trains) == 3 * (8 + 12)  # kuka3: 8 methods; SB3: 2 algorithms x 6
    kuka = [s.argv for s in trains if "veronica" in s.argv]
    regs = {a[a.index("--reg") + 1] for a in kuka}
    assert regs == set(KINDS)  # every regularizer kind, plus spectral norm as a network option
    assert sum("--spectral-norm" in a for a in kuka) == 3
    sb3 = [s.argv for s in trains if s.argv[1].startswith("sb3-")]
    assert {a[1] for a in sb3} == {"sb3-ppo", "sb3-sac"} and all("Pendulum-v1" in a for a in sb3)
    assert {a[a.index("--reg") + 1] for a in sb3 if "--reg" in a} == {"caps-spatial", "lcp", "ar", "sar"}
    assert sum("--spectral-norm" in a for a in sb3) == 6  # the spectral-norm row of PPO and SAC, 3 seeds
    assert all(s.resumable for s in trains if s.argv[1].startswith("sb3-"))  # train sb3-* --resume
    shared = [s for s in trains if "veronica-table1" in str(s.path)]  # none/gaussian/ar/sar train once
    assert len(shared) == 12
    argv = [
        "reproduce",
        "smoothness-zoo",
        "--dry-run",
        "--runs",
        str(tmp_path / "r"),
        "--reports",
        str(tmp_path),
    ]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert out.count(" to run  smoothpolicy ") == len(p.steps) == 3 * (20 + 8)  # trains + kuka3 evaluations
    assert not (tmp_path / "r").exists()


def _kuka_eval(errors, fft, tv, j):
    n = len(errors)
    return {
        "split": "test",
        "episodes": {"task_error": errors, "cost": [1.0] * n, "stable": [True] * n, "failed": [False] * n,
                     "x0": [[float(i)] for i in range(n)], "goal": [[0.0]] * n},
        "summary": {"fft_smoothness": fft, "action_tv": tv, "J": j},
    }  # fmt: skip


def test_zoo_report_from_hand_made_results(tmp_path):
    p = plan("smoothness-zoo", "quick", seeds=(0, 1), runs_root=tmp_path / "r", reports_root=tmp_path / "rep")
    kuka_table, ppo_table, _sac = p.spec.tables
    # LCP: two seeds of hand-made evaluations and a linear policy file whose bound is σ_max(W)
    W = torch.tensor([[3.0, 0.0], [0.0, 4.0]])
    for seed, (errs, fft, tv, j) in enumerate([([0.1, 0.3], 1.0, 0.2, 2.0), ([0.2, None], 3.0, 0.4, 4.0)]):
        d = p.run_path("kuka3-lcp", seed)
        _write(d / "eval-none.json", _kuka_eval(errs, fft, tv, j))
        pol = make_policy("mlp", 2, 2, (), normalize=False)
        with torch.no_grad():
            pol.net.net[0].weight.copy_(W)
        save_policy(pol, d / "policy.pt")
    rows = {r["label"]: r for r in zoo_numbers(kuka_table, _ctx(p))}
    lcp = rows["LCP"]
    assert lcp["seeds"] == 2 and lcp["episodes"] == 4
    assert lcp["measure"] == pytest.approx(0.2)  # mean of 0.1, 0.3, 0.2 (the diverged episode left out)
    assert (lcp["fft_smoothness"], lcp["action_tv"], lcp["J"]) == pytest.approx((2.0, 0.3, 3.0))
    assert lcp["lipschitz_bound"] == pytest.approx(4.0, rel=1e-6)
    assert rows["none"]["seeds"] == 0
    text = render_table(kuka_table, p)
    row = next(ln for ln in text.splitlines() if ln.startswith("| LCP |"))
    assert (
        row.startswith(f"| LCP | 2 | {sci(0.2)} [") and f"| {sci(2.0)} [" in row and f"| {sci(4.0)} " in row
    )
    assert "| none | 0 | – |" in text and "zoo_kuka3.png" in text
    assert (p.report_dir / "zoo_kuka3.png").stat().st_size > 0
    # SB3 PPO, CAPS: eval-final.json of `train sb3-ppo`
    for seed, rets in enumerate([[-100.0, -300.0], [-200.0, -200.0]]):
        _write(p.run_path("pendulum-ppo-caps", seed) / "eval-final.json",
               {"split": "test", "episodes": {"return": rets, "fft_smoothness": [0.5, 1.5], "action_tv": [0.1, 0.3]},
                "J": 1.0 + seed, "lipschitz_bound": 10.0})  # fmt: skip
    caps = next(r for r in zoo_numbers(ppo_table, _ctx(p)) if r["label"] == "CAPS")
    assert caps["measure"] == pytest.approx(-200.0) and caps["fft_smoothness"] == pytest.approx(1.0)
    assert caps["J"] == pytest.approx(1.5) and caps["lipschitz_bound"] == pytest.approx(10.0)
    lo, hi = caps["measure_ci95"]
    assert -300.0 <= lo <= -200.0 <= hi <= -100.0
    assert "return" in render_table(ppo_table, p)
    np.testing.assert_equal(caps["action_tv"], 0.2)


def _ctx(p):
    from smoothpolicy.reproduce.summary import _Ctx

    return _Ctx(p)


def test_zoo_paired_against_none_by_seed(tmp_path):
    """LCP's J is half of none's and its FFT smoothness twice, on every seed, and its return 10 higher: every
    resample of the seeds gives exactly those, so the intervals are the points and the verdicts certain; a
    third method with one seed only has no paired row."""
    from smoothpolicy.reproduce.summary import zoo_paired

    p = plan("smoothness-zoo", "quick", runs_root=tmp_path / "r", reports_root=tmp_path / "rep")
    sac_table = p.spec.tables[2]
    for seed in range(3):
        for name, ret, fft, j in (("none", -200.0, 1.0, 4.0), ("lcp", -190.0, 2.0, 2.0)):
            base = -10.0 * seed  # seeds differ; the pairing removes it
            _write(p.run_path(f"pendulum-sac-{name}", seed) / "eval-final.json",
                   {"split": "test", "episodes": {"return": [ret + base - 1, ret + base + 1],
                                                  "fft_smoothness": [fft * (1 + seed)] * 2, "action_tv": [0.1, 0.1]},
                    "J": j * (1 + seed), "lipschitz_bound": 5.0})  # fmt: skip
    _write(p.run_path("pendulum-sac-ar", 0) / "eval-final.json",
           {"split": "test", "episodes": {"return": [-150.0], "fft_smoothness": [1.0], "action_tv": [0.1]},
            "J": 1.0, "lipschitz_bound": 5.0})  # fmt: skip
    rows = zoo_numbers(sac_table, _ctx(p))
    paired = {r["label"]: r for r in zoo_paired(rows)}
    lcp = paired["LCP"]
    assert lcp["seeds"] == [0, 1, 2]
    assert lcp["measure_diff"]["difference"] == pytest.approx(10.0)
    assert (
        lcp["measure_diff"]["ci95"] == pytest.approx([10.0, 10.0]) and lcp["measure_diff"]["verdict"] == "B"
    )
    assert lcp["J_ratio"]["ratio"] == pytest.approx(0.5) and lcp["J_ratio"]["ci95"] == pytest.approx(
        [0.5, 0.5]
    )
    assert (
        lcp["fft_smoothness_ratio"]["ratio"] == pytest.approx(2.0)
        and lcp["fft_smoothness_ratio"]["verdict"] == "B"
    )
    assert paired["AR (SR²L)"]["measure_diff"] is None  # one seed: no interval, no row
    text = render_table(sac_table, p)
    line = next(ln for ln in text.splitlines() if ln.startswith("| LCP | 3 | ") and "better" in ln)
    assert "| smoother |" in line and "| rougher |" in line and f"{sci(10.0)} [" in line
    assert not any(ln.startswith("| AR (SR²L) | 1 | ") and "n.s." in ln for ln in text.splitlines())


def test_zoo_log_axis_only_for_positive_measures_spread_widely():
    from smoothpolicy.reproduce.summary import zoo_log_axis

    assert zoo_log_axis([0.022, 0.026, 0.17, 0.66])  # kuka3: 30x between the best and the failing method
    assert not zoo_log_axis([0.022, 0.026, 0.039])  # within 2x: linear reads better
    assert not zoo_log_axis([-972.0, -136.0])  # returns are negative: no log axis
    assert not zoo_log_axis([0.0, 0.5])  # a zero has no logarithm
    assert not zoo_log_axis([])
    assert zoo_log_axis([1.0, 20.0]) and not zoo_log_axis([1.0, 19.9])  # the threshold is inclusive
