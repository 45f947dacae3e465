"""The `reproduce spacil-table1` page with several seeds: GAIL/SPaCIL cells as the mean over seeds with a
95 % bootstrap interval, the normalized score with its stated references, the paired SPaCIL-vs-GAIL block
and issue 17's target; with one seed the page of before ("one seed, no interval")."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smoothpolicy.evaluation import bootstrap_ci, imitation_comparison, normalized_score, random_policy_return
from smoothpolicy.reproduce import plan

EXPERT_EPISODES = 10  # R_random runs as many episodes as the expert's evaluation: cheap for a test
GAIL = {0: (1000.0, 1.0, 4.0), 1: (1400.0, 1.3, 5.0), 2: (1200.0, 1.1, 4.5)}  # seed: (return, J, J_raw)
SPACIL = {0: (1010.0, 0.30, 1.2), 2: (1190.0, 0.33, 1.35)}  # seed 1 missing; J = 0.3 × GAIL's


def _write(path, rec):
    path.mkdir(parents=True, exist_ok=True)
    (path / "eval-final.json").write_text(json.dumps(rec))


def _final(ret, j, j_raw):
    return {"split": "test", "return_mean": ret, "return_std": 5.0, "J": j, "J_raw": j_raw, "episodes": 100}


def _fill(p):
    expert = p.run_path("hopper-expert", None)
    expert.mkdir(parents=True)
    row = {"noise_std": 0.0, "return_mean": 3000.0, "return_std": 10.0, "J": 0.5, "J_raw": 2.0}
    rec = {"env_id": "Hopper-v5", "split": "test", "rows": [{**row, "episodes": EXPERT_EPISODES}]}
    (expert / "eval-perturb.json").write_text(json.dumps(rec))
    for run, values in (("hopper-gail", GAIL), ("hopper-spacil", SPACIL)):
        for seed in set(values) & set(p.seeds):
            _write(p.run_path(run, seed), _final(*values[seed]))


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    from smoothpolicy.reproduce.summary import render_table

    root = tmp_path_factory.mktemp("imit")
    p = plan("spacil-table1", "quick", seeds=(0, 1, 2), runs_root=root / "r", reports_root=root / "p")
    _fill(p)
    return p, render_table(p.spec.tables[0], p)


def test_cells_are_means_over_seeds_with_their_intervals(page):
    _, text = page
    r_random = random_policy_return("Hopper-v5", episodes=EXPERT_EPISODES, split="test")["return_mean"]
    rets = np.array([v[0] for v in GAIL.values()])
    lo, hi = bootstrap_ci(rets, "task_error_mean")
    score = normalized_score(rets, 3000.0, r_random)
    s_lo, s_hi = bootstrap_ci(score, "task_error_mean")
    j = np.array([v[1] for v in GAIL.values()])
    j_lo, j_hi = bootstrap_ci(j, "task_error_mean")
    row = next(line for line in text.splitlines() if line.startswith("| Hopper | GAIL |"))
    assert f"| {rets.mean():.2f} [{lo:.2f}, {hi:.2f}] |" in row
    assert f"| {score.mean():.3f} [{s_lo:.3f}, {s_hi:.3f}] |" in row
    assert f"| {j.mean():.4g} [{j_lo:.4g}, {j_hi:.4g}] |" in row
    spacil_row = next(line for line in text.splitlines() if line.startswith("| Hopper | SPaCIL |"))
    assert spacil_row.count("(2/3 seeds)") == 4  # return, score, J, J_raw: seed 1 is missing
    # the references are stated under the table; the expert is the reference score 1
    assert "R_expert = 3000.00" in text and f"R_random = {r_random:.2f}" in text
    assert "| Hopper | Expert | 3000.00 ± 10.00 |" in text and "1 (reference)" in text
    assert "Reacher: no expert return yet" in text  # the other environment has not run
    assert "mean over the 3 seeds [95 % percentile-bootstrap interval over seeds" in text
    assert "one seed, no interval" not in text


def test_the_paired_block_and_the_target_use_the_shared_seeds(page):
    p, text = page
    nums = json.loads((p.report_dir / "imitation.json").read_text())
    hopper = next(n for n in nums if n["env"] == "Hopper")
    gail = {s: _final(*v) for s, v in GAIL.items()}
    spacil = {s: _final(*v) for s, v in SPACIL.items()}
    want = imitation_comparison(
        gail, spacil, expert_return=3000.0, random_return=hopper["random"]["return_mean"]
    )
    assert hopper["paired"] == json.loads(json.dumps(want["paired"]))
    assert hopper["paired"]["seeds"] == [0, 2]
    d, jr = hopper["paired"]["return_difference"], hopper["paired"]["J_ratio"]
    row = next(line for line in text.splitlines() if line.startswith("| Hopper | 0, 2 |"))
    assert f"{d['difference']:.2f} [{d['ci95'][0]:.2f}, {d['ci95'][1]:.2f}]: no significant difference" in row
    assert jr["ratio"] == pytest.approx(0.3) and "SPaCIL is better than GAIL" in row
    assert (
        "- Hopper, issue 17's target: J ≤ 0.75× GAIL's at a return not significantly below GAIL's: met ("
        in text
    )
    assert "- Reacher, issue 17's target:" in text and "not decided" in text


def test_one_seed_keeps_the_page_of_before(tmp_path):
    from smoothpolicy.reproduce.summary import render_table

    p = plan("spacil-table1", "quick", seeds=(0,), runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    _fill(p)
    text = render_table(p.spec.tables[0], p)
    assert "mean ± std over episodes (one seed, no interval)" in text
    assert "| Hopper | GAIL | 1000.00 ± 5.00 |" in text and "| Hopper | SPaCIL | 1010.00 ± 5.00 |" in text
    assert "| env | | return (ours) | return (paper) | J (ours) | J (paper) |" in text
    assert "paired" not in text and "[" not in text  # no interval anywhere
    assert not (p.report_dir / "imitation.json").exists()


def test_no_random_return_means_no_score_and_says_why(tmp_path):
    from smoothpolicy.reproduce.summary import render_table

    p = plan("spacil-table1", "quick", seeds=(0, 1, 2), runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    _fill(p)
    perturb = p.run_path("hopper-expert", None) / "eval-perturb.json"
    rec = json.loads(perturb.read_text())
    perturb.write_text(json.dumps({**rec, "env_id": "NoSuchEnv-v0"}))  # R_random cannot be computed
    text = render_table(p.spec.tables[0], p)
    assert "R_random not computed (UsageError: --env 'NoSuchEnv-v0' is not a registered" in text
    row = next(line for line in text.splitlines() if line.startswith("| Hopper | GAIL |"))
    assert row.split(" | ")[4] == "–"  # no normalized score; the other cells stay
    assert "1200.00 [" in row and "- Hopper, issue 17's target: J ≤ 0.75× GAIL's" in text


def test_the_zero_action_reference_and_each_methods_gain_over_it(tmp_path):
    from smoothpolicy.evaluation import gym_episode_seed, zero_action_return
    from smoothpolicy.reproduce.summary import render_table

    p = plan("spacil-table1", "quick", seeds=(0, 1, 2), runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    _fill(p)
    zero = zero_action_return("Hopper-v5", episodes=EXPERT_EPISODES, split="test")
    resets = [gym_episode_seed("test") + k for k in range(EXPERT_EPISODES)]
    assert zero["reset_seeds"] == resets
    offsets = {0: 2.0, 1: -1.0, 2: 4.0}  # GAIL's seed s returns the zero action's + offset on every reset
    for s, off in offsets.items():
        path = p.run_path("hopper-gail", s) / "eval-final.json"
        rec = json.loads(path.read_text())
        rets = [r + off for r in zero["returns"]][::-1]  # in another order: the pairing is by reset
        path.write_text(json.dumps({**rec, "returns": rets, "reset_seeds": resets[::-1]}))
    text = render_table(p.spec.tables[0], p)
    nums = json.loads((p.report_dir / "imitation.json").read_text())
    z = next(n for n in nums if n["env"] == "Hopper")["zero_action"]
    assert z["returns"] == pytest.approx(zero["returns"], rel=1e-12)
    random = next(n for n in nums if n["env"] == "Hopper")["random"]["return_mean"]
    assert z["score"] == pytest.approx(normalized_score(zero["return_mean"], 3000.0, random))
    gain = z["gain"]["GAIL"]
    assert gain["values"] == pytest.approx([2.0, -1.0, 4.0]) and gain["mean"] == pytest.approx(5.0 / 3)
    lo, hi = bootstrap_ci(np.array([2.0, -1.0, 4.0]), "task_error_mean")
    row = f"| Hopper | {zero['return_mean']:.2f} ({z['score']:.3f}) | 1.67 [{lo:.2f}, {hi:.2f}] | – |"
    assert row in text.splitlines()
    assert z["gain"]["SPaCIL"] is None  # its records carry no per-episode returns
    assert f"the zero action (the action 0 at every step, the same resets): {zero['return_mean']:.2f}" in text
