"""Paired learning curves of our TRPO and sb3-contrib's TRPO (issue 17, item 1: TRPO parity).

Arms (``--arms``):

- ``ours``: our TRPO with the quick preset (:func:`trpo_preset`; GAIL/SPaCIL's generator, the `expert`
  default until 2026-12-22): batch 5000 over 8 copies, γ 0.99, GAE λ 0.97, KL 0.01, CG 10 / damping 0.01,
  line search ×0.8 × 10, critic 10 epochs × 256 at 1e-3, 400-300 / 100-100 tanh, log-std 0, observation
  normalization.
- ``ours-sb3``: the same with :data:`smoothpolicy.algorithms.trpo.SB3_MATCHING` (KL averaged over the
  action dimensions, KL(new‖old) in the line search, per-step normalizer, PyTorch-default init, Adam ε
  1e-5): one update of it equals sb3-contrib's ``train()`` (tests/algorithms/test_trpo_parity.py), and its
  rollout's normalized observations and bootstraps equal sb3's (tests/algorithms/test_trpo_sampling.py).
  Curves of this arm from before that fix are set aside (``*-stale``) and rerun.
- ``sb3``: sb3-contrib's TRPO with the same hyperparameters (:func:`sb3_reference`, ``ortho_init=False``),
  the comparison behind docs/RESULTS.md's 53 %.
- ``sb3-zoo``: sb3-contrib's TRPO with rl-baselines3-zoo's tuned MuJoCo hyperparameters (2 copies × 1024
  steps, minibatch 128, γ 0.99, λ 0.95, CG 25 / damping 0.1, 20 critic epochs at 1e-3, observation and
  reward normalization, SB3's default 64-64 tanh networks with orthogonal init): the issue's second target.
- ``ours-zoo``: our TRPO with the ``zoo`` preset (the `expert` default since 2026-12-22: the same row,
  sb3-contrib's update ``SB3_MATCHING`` with orthogonal init, :class:`~smoothpolicy.algorithms.trpo.RewardScaler`
  for the reward normalization); its batch is the preset's 2048, not ``--steps``' 5000 of the other arms of ours.

Every arm and seed is evaluated every ``--every`` environment steps (and at the end) by its mean action on
the same ``--eval-episodes`` seeded episodes (paired starts). The report gives, per budget point, each
arm's mean return over seeds with a 95 % percentile-bootstrap interval over seeds and the ratio of its
mean to sb3's with a 95 % interval (seeds resampled independently per arm: the arms share evaluation
starts, not random streams). Issue 17's target: ``ours`` ≥ 0.9 × ``sb3`` at each budget, and ``ours`` ≥
``sb3-zoo`` at 300k Hopper steps.

    # issue 17's sizes: Hopper-v5 5 seeds × 250k and 3 seeds × 1M (with sb3-zoo), Walker2d-v5 3 seeds × 250k
    OMP_NUM_THREADS=1 python benchmarks/trpo_parity.py --suite issue17 --out runs/trpo-parity
    # one setting
    OMP_NUM_THREADS=1 python benchmarks/trpo_parity.py --env Hopper-v5 --steps 250000 --seeds 0 1 2 3 4
    # smoke test (seconds): 1 seed, 2 iterations of 1000 steps, 2 evaluation episodes
    OMP_NUM_THREADS=1 python benchmarks/trpo_parity.py --quick --out /tmp/trpo-parity-smoke
    # the report and figures of whatever has finished, training nothing (e.g. while runs are under way)
    python benchmarks/trpo_parity.py --env Hopper-v5 --steps 1000000 --seeds 0 1 2 --every 100000 --report-only

Each finished (setting, arm, seed) is written to ``OUT/curves/*.json`` and skipped when the script runs
again, so an interrupted suite continues where it stopped (our runs also resume inside a run from their
checkpoint; an sb3-contrib run restarts). ``OUT/report.json`` and ``OUT/report.md`` are rewritten after
every run.
"""

from __future__ import annotations

import argparse
import io
import json
import platform
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

ARMS = ("ours", "ours-sb3", "sb3", "sb3-zoo", "ours-zoo")
# ``ours-sb3`` runs before the fix of its V(s_{t+1}) (trpo.seen_next_features, docs/BENCHMARKS.md "Learning
# curves: what differs outside the update") carry no "revision"; they are moved aside and rerun.
OURS_SB3_REVISION = 2
EVAL_SEED = 10**7  # the evaluation episodes' starts: env.reset(seed=EVAL_SEED + k), the same for every arm
BOOT_RESAMPLES, BOOT_SEED = 10_000, 20_240_601

# rl-baselines3-zoo hyperparams/trpo.yml, the MuJoCo defaults (Hopper-v4, Walker2d-v4 "Tuned")
ZOO_MUJOCO = dict(
    n_envs=2,
    n_steps=1024,
    batch_size=128,
    gamma=0.99,
    gae_lambda=0.95,
    sub_sampling_factor=1,
    cg_max_steps=25,
    cg_damping=0.1,
    n_critic_updates=20,
    learning_rate=1e-3,
)


@dataclass(frozen=True)
class Setting:
    """One comparison: an environment, a budget, seeds, arms and the evaluation schedule."""

    env_id: str
    steps: int
    seeds: tuple[int, ...]
    arms: tuple[str, ...]
    every: int
    eval_episodes: int
    batch_size: int = 5000

    @property
    def name(self) -> str:
        return f"{self.env_id}-{self.steps}"

    def points(self) -> list[int]:
        """The environment-step counts at which every arm is evaluated (the last one is ``steps``)."""
        return sorted({*range(self.every, self.steps, self.every), self.steps})


def suite(name: str, arms: tuple[str, ...] | None) -> list[Setting]:
    if name == "issue17":
        return [
            Setting("Hopper-v5", 250_000, (0, 1, 2, 3, 4), arms or ("ours", "ours-sb3", "sb3"), 50_000, 10),
            Setting("Walker2d-v5", 250_000, (0, 1, 2), arms or ("ours", "ours-sb3", "sb3"), 50_000, 10),
            Setting("Hopper-v5", 1_000_000, (0, 1, 2), arms or ARMS, 100_000, 10),
        ]
    raise ValueError(f"unknown suite {name!r}")


# --------------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------------


def evaluate(act_fn, env_id: str, episodes: int) -> list[float]:
    """Returns of ``act_fn``'s actions on the ``episodes`` shared evaluation starts."""
    from smoothpolicy.sim.gym_utils import run_episodes

    return [float(r) for r in run_episodes(act_fn, env_id, episodes, seed=EVAL_SEED).returns]


def _sb3_act_fn(model, env):
    def act(obs: torch.Tensor) -> torch.Tensor:
        a, _ = model.predict(env.normalize_obs(obs.double().numpy()), deterministic=True)
        return torch.as_tensor(np.asarray(a), dtype=torch.float32)

    return act


# --------------------------------------------------------------------------------------------------
# Arms
# --------------------------------------------------------------------------------------------------


def _our_config(setting: Setting, arm: str, seed: int):
    from smoothpolicy.algorithms.trpo import sb3_matching, trpo_preset

    # ours-zoo: the preset's own batch (2 copies × 1024 steps; a smoke test's 1000 keeps 2 copies)
    if arm == "ours-zoo":
        cfg = trpo_preset("zoo", setting.env_id, seed=seed)
        batch = min(cfg.batch_size, setting.batch_size)
        return replace(cfg, iterations=-(-setting.steps // batch), batch_size=batch, eval_every=10**6,
                       eval_episodes=1)  # fmt: skip
    iterations = -(-setting.steps // setting.batch_size)
    cfg = trpo_preset("quick", setting.env_id, seed=seed)
    cfg = replace(
        cfg, iterations=iterations, batch_size=setting.batch_size, eval_every=10**6, eval_episodes=1
    )
    return sb3_matching(cfg) if arm == "ours-sb3" else cfg


def run_ours(setting: Setting, arm: str, seed: int, out: Path) -> dict[str, Any]:
    """Our TRPO through its own loop with a hook that evaluates at the budget points."""
    from smoothpolicy.algorithms.trpo import TRPOHooks, mean_action, resume_check, train_with_hooks
    from smoothpolicy.runs import RunFolder

    points = setting.points()

    class Curve(TRPOHooks):
        """Evaluates the mean action when the environment steps reach a budget point (the training's
        random streams are not touched: plain TRPO's run)."""

        def __init__(self) -> None:
            self.steps, self.curve = 0, []

        def setup(self, policy, value, generator) -> None:
            self.policy = policy

        def after_update(self, batch, obs, step) -> dict[str, float]:
            before, self.steps = self.steps, self.steps + batch.size
            crossed = [p for p in points if before < p <= self.steps]
            if not crossed:
                return {}
            rets = evaluate(mean_action(self.policy), setting.env_id, setting.eval_episodes)
            self.curve += [{"point": p, "env_steps": self.steps, "returns": rets} for p in crossed]
            return {"curve_return": float(np.mean(rets))}

        def state_dict(self) -> dict[str, Any]:
            return {"curve_json": torch.tensor(list(json.dumps(self.curve).encode()), dtype=torch.uint8)}

        def load_state_dict(self, state) -> None:
            self.curve = json.loads(bytes(state["curve_json"].tolist()).decode())
            self.steps = int(state["env_steps"])

    cfg = _our_config(setting, arm, seed)
    folder = out / "runs" / f"{setting.name}-{arm}-seed{seed}"
    resume = (folder / "checkpoint.pt").exists()
    run = RunFolder(folder, "trpo", asdict(cfg), resume=resume, check=resume_check, meta={"device": "cpu"})
    hooks = Curve()
    train_with_hooks(cfg, run, hooks, resume=resume, progress=False)
    return {"curve": hooks.curve, "config": asdict(cfg)}


def _sb3_model(setting: Setting, arm: str, seed: int):
    from smoothpolicy.algorithms.trpo import sb3_reference

    if arm == "sb3":
        return sb3_reference(_our_config(setting, "ours", seed), seed=seed)
    from sb3_contrib import TRPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    zoo = dict(ZOO_MUJOCO)
    env = VecNormalize(make_vec_env(setting.env_id, n_envs=zoo.pop("n_envs"), seed=seed), gamma=zoo["gamma"])
    return TRPO("MlpPolicy", env, seed=seed, device="cpu", **zoo), env


def run_sb3(setting: Setting, arm: str, seed: int, out: Path) -> dict[str, Any]:
    """sb3-contrib's TRPO; evaluated after the update that crosses each budget point."""
    from stable_baselines3.common.callbacks import BaseCallback

    model, env = _sb3_model(setting, arm, seed)
    points = setting.points()
    curve: list[dict[str, Any]] = []

    def record(final: bool) -> None:
        """Evaluate now for every budget point reached (all the remaining ones at the end)."""
        done = {c["point"] for c in curve}
        todo = [p for p in points if p not in done and (final or p <= model.num_timesteps)]
        if todo:
            rets = evaluate(_sb3_act_fn(model, env), setting.env_id, setting.eval_episodes)
            curve.extend({"point": p, "env_steps": int(model.num_timesteps), "returns": rets} for p in todo)

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:  # the previous rollout's update has run
            record(final=False)

    try:
        model.learn(total_timesteps=setting.steps, callback=Curve())
        record(final=True)
    finally:
        env.close()
    return {
        "curve": curve,
        "config": {k: v for k, v in model.__dict__.items() if isinstance(v, (int, float, str))},
    }


# --------------------------------------------------------------------------------------------------
# Probe: the two updates on the same batches (minutes, no learning curve)
# --------------------------------------------------------------------------------------------------


def probe(env_id: str, iterations: int, seed: int) -> list[dict[str, float]]:
    """Train our default TRPO for ``iterations`` and, on each batch, also apply sb3-contrib's update rule
    (``kl_over_actions="mean"``, ``line_search_kl="new_old"``) to a copy of the policy; record both steps'
    surrogate gain, joint KL(old ‖ new) and length, and how far the batch's re-normalization moved the
    policy (KL between the policy on the observations normalized as sampled and as re-normalized)."""
    import copy

    from smoothpolicy.algorithms.trpo import (
        build_actor_critic,
        fit_value,
        flat_params,
        gae,
        gaussian_kl,
        sample_actions,
        trpo_preset,
        trpo_step,
    )
    from smoothpolicy.sim.gym_utils import VecSampler, env_info

    cfg = trpo_preset("quick", env_id, seed=seed)
    info = env_info(env_id)
    gen = torch.Generator().manual_seed(cfg.seed)
    policy, value = build_actor_critic(cfg, info.obs_dim, info.act_dim, info.act_low, info.act_high, gen, {})
    net = policy.net
    opt = torch.optim.Adam(value.parameters(), lr=cfg.value_lr)
    sampler = VecSampler(env_id, cfg.num_envs, seed=cfg.seed * 100_003)
    act_fn = sample_actions(policy, gen)
    step_kw = dict(
        max_kl=cfg.max_kl,
        damping=cfg.damping,
        cg_iters=cfg.cg_iters,
        line_search_steps=cfg.line_search_steps,
        line_search_shrink=cfg.line_search_shrink,
    )
    rows = []
    try:
        for it in range(iterations):
            batch = sampler.sample(act_fn, cfg.batch_size)
            obs = torch.as_tensor(batch.obs, dtype=torch.float32)
            with torch.no_grad():
                sampled_mean = net(policy.features(obs))
            policy.normalizer.update(torch.as_tensor(batch.obs))
            with torch.no_grad():
                feats = policy.features(obs)
                old_mean, log_std = net(feats), net.log_std.detach().clone()
                drift = float(gaussian_kl(sampled_mean, log_std, old_mean, log_std).mean())
                nxt = policy.features(torch.as_tensor(batch.next_obs, dtype=torch.float32))
                v, vn = value(feats).squeeze(-1).double().numpy(), value(nxt).squeeze(-1).double().numpy()
            adv, target = gae(batch.reward, v, vn, batch.terminated, batch.end, cfg.gamma, cfg.gae_lambda)
            a = torch.as_tensor(adv, dtype=torch.float32)
            a = (a - a.mean()) / (a.std() + 1e-8)
            act = torch.as_tensor(batch.act, dtype=torch.float32)
            theta = flat_params(net)
            other = copy.deepcopy(net)
            row: dict[str, float] = {"iteration": it + 1, "renormalization_kl": drift}
            for name, module, kw in (
                ("ours", net, {}),
                ("sb3", other, {"kl_over_actions": "mean", "line_search_kl": "new_old"}),
            ):
                st = trpo_step(module, feats, act, a, **step_kw, **kw)
                with torch.no_grad():
                    joint = float(gaussian_kl(old_mean, log_std, module(feats), module.log_std).mean())
                row[f"{name}_surrogate_gain"] = st.surrogate_after - st.surrogate_before
                row[f"{name}_joint_kl"] = joint
                row[f"{name}_step_norm"] = float((flat_params(module) - theta).norm())
                row[f"{name}_step_fraction"] = st.step_fraction
            fit_value(
                value,
                opt,
                feats,
                torch.as_tensor(target, dtype=torch.float32),
                epochs=cfg.value_epochs,
                minibatch=cfg.value_minibatch,
                generator=gen,
            )
            rets = batch.episode_returns
            row["train_return"] = float(rets.mean()) if len(rets) else float("nan")
            rows.append(row)
            print(json.dumps(row), flush=True)
    finally:
        sampler.close()
    return rows


# --------------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------------


def _boot_means(values: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    idx = rng.integers(0, len(values), size=(BOOT_RESAMPLES, len(values)))
    return values[idx].mean(axis=1)


def summarize(setting: Setting, results: dict[tuple[str, int], dict[str, Any]]) -> dict[str, Any]:
    """Per budget point and arm: the mean over seeds of each seed's mean evaluation return, its 95 %
    bootstrap interval over seeds, and the ratios to ``sb3`` and ``sb3-zoo`` (where they ran) with intervals."""
    rows = []
    for point in setting.points():
        row: dict[str, Any] = {"env_steps": point}
        per_arm: dict[str, np.ndarray] = {}
        for arm in setting.arms:
            vals = [
                float(np.mean(c["returns"]))
                for s in setting.seeds
                for c in results.get((arm, s), {}).get("curve", [])
                if c["point"] == point
            ]
            if not vals:
                continue
            v = np.asarray(vals)
            per_arm[arm] = v
            boot = _boot_means(v, np.random.default_rng(BOOT_SEED))
            row[arm] = {
                "mean": float(v.mean()),
                "ci95": [float(q) for q in np.quantile(boot, [0.025, 0.975])],
                "seeds": vals,
            }
        # each arm's ratio to sb3 (the parity target) and to sb3-zoo (the default-vs-rl-zoo target)
        for ref_arm, key, ci_key in (
            ("sb3", "ratio_to_sb3", "ratio_ci95"),
            ("sb3-zoo", "ratio_to_zoo", "ratio_zoo_ci95"),
        ):
            if ref_arm not in per_arm or per_arm[ref_arm].mean() == 0:
                continue
            ref = _boot_means(per_arm[ref_arm], np.random.default_rng(BOOT_SEED + 1))
            for arm, v in per_arm.items():
                if arm == ref_arm:
                    continue
                ratio = _boot_means(v, np.random.default_rng(BOOT_SEED)) / ref
                row[arm][key] = float(v.mean() / per_arm[ref_arm].mean())
                row[arm][ci_key] = [float(q) for q in np.quantile(ratio, [0.025, 0.975])]
        rows.append(row)
    return {"setting": asdict(setting), "points": rows}


def markdown(summaries: list[dict[str, Any]]) -> str:
    """The report's tables: mean return over seeds [95 % interval] per arm, ``ours`` and ``ours-sb3``'s ratio
    to sb3 and ``ours`` and ``ours-zoo``'s to sb3-zoo (where those arms ran)."""
    lines = []
    for s in summaries:
        st = s["setting"]
        arms = st["arms"]
        # the pairs the issue compares: our arms with sb3's hyperparameters against sb3, and the expert default
        # (ours-zoo; ours until 2026-12-22) against sb3 with rl-zoo's (report.json keeps every ratio)
        ratios = [a for a in arms if a in ("ours", "ours-sb3")] if "sb3" in arms else []
        zoo = [a for a in arms if a in ("ours", "ours-zoo")] if "sb3-zoo" in arms else []
        lines += [f"### {st['env_id']}, {len(st['seeds'])} seeds, {st['steps']:,} steps", ""]
        header = ["env steps", *arms, *(f"{a} / sb3" for a in ratios), *(f"{a} / sb3-zoo" for a in zoo)]
        lines += ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        for row in s["points"]:
            cells = [f"{row['env_steps']:,}"]
            for arm in arms:
                a = row.get(arm)
                cells.append(
                    "–" if a is None else f"{a['mean']:.0f} [{a['ci95'][0]:.0f}, {a['ci95'][1]:.0f}]"
                )
            for names, key, ci in (
                (ratios, "ratio_to_sb3", "ratio_ci95"),
                (zoo, "ratio_to_zoo", "ratio_zoo_ci95"),
            ):
                for arm in names:
                    a = row.get(arm, {})
                    cells.append(f"{a[key]:.2f} [{a[ci][0]:.2f}, {a[ci][1]:.2f}]" if key in a else "–")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def plot(summary: dict[str, Any], path: Path) -> Path | None:
    """One setting's learning curves side by side: each arm's mean return over seeds against environment
    steps, its 95 % bootstrap interval over seeds shaded; ``None`` when no point has a value yet."""
    from smoothpolicy.reporting.report import _plt
    from smoothpolicy.runio import atomic_write_bytes

    st = summary["setting"]
    series = {
        arm: [(r["env_steps"], r[arm]["mean"], *r[arm]["ci95"]) for r in summary["points"] if arm in r]
        for arm in st["arms"]
    }
    if not any(series.values()):
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    for arm, pts in series.items():
        if not pts:
            continue
        x, m, lo, hi = (np.asarray(v, dtype=float) for v in zip(*pts, strict=True))
        (line,) = ax.plot(x, m, marker="o", markersize=3, label=arm)
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15, linewidth=0)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"return ({st['eval_episodes']} episodes, mean action)")
    ax.set_title(f"{st['env_id']}: mean over {len(st['seeds'])} seeds, 95 % interval shaded")
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


PROVENANCE = ("smoothpolicy", "stable-baselines3", "sb3-contrib", "gymnasium", "mujoco", "numpy")


def _version(name: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


def _write_report(out: Path, summaries: list[dict[str, Any]], machine: dict[str, Any]) -> None:
    """``report.json``, ``report.md`` and one ``curves-ENV-STEPS.png`` per setting, each written atomically."""
    from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

    atomic_write_json(out / "report.json", {"summaries": summaries, "machine": machine})
    atomic_write_bytes(out / "report.md", markdown(summaries).encode())
    for s in summaries:
        plot(s, out / f"curves-{s['setting']['env_id']}-{s['setting']['steps']}.png")


# --------------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------------


def _set_aside_stale(out: Path, setting: Setting, arm: str, seed: int, path: Path) -> None:
    """Rename a stale ``ours-sb3`` curve and its run folder (``*-stale``; nothing deleted) so it is rerun."""
    folder = out / "runs" / f"{setting.name}-{arm}-seed{seed}"
    for old in (path, folder):
        if old.exists():
            new = old.with_name(f"{old.stem}-stale{old.suffix}")
            if new.exists():
                _fail(f"{old} is from before the ours-sb3 fix and {new} exists already; move one away.")
            old.rename(new)
    print(f"{path.name}: from before the ours-sb3 V(s_t+1) fix; set aside as *-stale, rerunning", flush=True)


def _fail(msg: str) -> None:
    print(f"error: {msg}", file=sys.stderr)
    raise SystemExit(2)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", choices=["issue17"], help="run issue 17's three settings")
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--steps", type=int, default=250_000, help="environment steps per run")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--arms", nargs="+", help=f"subset of {', '.join(ARMS)}")
    ap.add_argument("--every", type=int, default=50_000, help="evaluate every this many environment steps")
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument(
        "--quick", action="store_true", help="smoke test: 1 seed, 2 iterations of 1000 steps, 2 episodes"
    )
    ap.add_argument(
        "--probe",
        type=int,
        metavar="ITERATIONS",
        help="instead of curves: our default TRPO for this many iterations, with sb3-contrib's update rule "
        "applied to a copy of the policy on each batch (OUT/probe-ENV.json)",
    )
    ap.add_argument(
        "--report-only",
        action="store_true",
        help="write OUT's report and figures from the curves already in OUT/curves; train nothing (a missing "
        "arm or seed is left out of the means)",
    )
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default="runs/trpo-parity")
    args = ap.parse_args(argv)

    arms = tuple(args.arms) if args.arms else None
    for arm in arms or ():
        if arm not in ARMS:
            _fail(f"--arms holds {arm!r}; use some of {', '.join(ARMS)}.")
    for name in (
        "steps",
        "every",
        "eval_episodes",
        "threads",
        *(("probe",) if args.probe is not None else ()),
    ):
        if getattr(args, name) < 1:
            _fail(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(args, name)}.")
    from smoothpolicy.runio import UsageError
    from smoothpolicy.sim.gym_utils import check_env_id

    try:
        check_env_id(args.env)
    except UsageError as err:
        _fail(str(err))
    torch.set_num_threads(args.threads)

    from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

    out = Path(args.out)
    if args.probe is not None:
        out.mkdir(parents=True, exist_ok=True)
        rows = probe(args.env, args.probe, args.seeds[0])
        keys = [k for k in rows[0] if k != "iteration"]
        means = {k: float(np.mean([r[k] for r in rows])) for k in keys}
        atomic_write_json(
            out / f"probe-{args.env}.json",
            {"env_id": args.env, "seed": args.seeds[0], "rows": rows, "means": means},
        )
        print(json.dumps({"means": means}, indent=1))
        return
    if args.quick:
        settings = [Setting(args.env, 2000, (args.seeds[0],), arms or ARMS, 1000, 2, batch_size=1000)]
    elif args.suite:
        settings = suite(args.suite, arms)
    else:
        settings = [
            Setting(
                args.env,
                args.steps,
                tuple(args.seeds),
                arms or ("ours", "ours-sb3", "sb3"),
                args.every,
                args.eval_episodes,
            )
        ]

    (out / "curves").mkdir(parents=True, exist_ok=True)
    machine = {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "machine": platform.machine(),
        "threads": args.threads,
        # what else decides a curve (curves written before 2026-12-25 do not name these)
        "packages": {name: _version(name) for name in PROVENANCE},
    }
    summaries = []
    for setting in settings:
        results: dict[tuple[str, int], dict[str, Any]] = {}
        for seed in setting.seeds:
            for arm in setting.arms:
                path = out / "curves" / f"{setting.name}-{arm}-seed{seed}.json"
                if path.exists():
                    cached = json.loads(path.read_text())
                    if arm != "ours-sb3" or cached.get("revision") == OURS_SB3_REVISION:
                        results[(arm, seed)] = cached
                        continue
                    if args.report_only:
                        continue
                    _set_aside_stale(out, setting, arm, seed, path)
                if args.report_only:  # report what has finished; train nothing
                    continue
                if arm == "ours-sb3":  # an interrupted run resumes only if it was started after the fix
                    folder = out / "runs" / f"{setting.name}-{arm}-seed{seed}"
                    marker = folder.with_name(folder.name + ".revision")
                    started = marker.read_text().strip() if marker.exists() else None
                    if folder.exists() and started != str(OURS_SB3_REVISION):
                        _set_aside_stale(out, setting, arm, seed, path)
                    folder.parent.mkdir(parents=True, exist_ok=True)
                    atomic_write_bytes(marker, f"{OURS_SB3_REVISION}\n".encode())
                t0 = time.perf_counter()
                res = (run_ours if arm.startswith("ours") else run_sb3)(setting, arm, seed, out)
                if arm == "ours-sb3":
                    res["revision"] = OURS_SB3_REVISION
                res.update(
                    arm=arm,
                    seed=seed,
                    env_id=setting.env_id,
                    seconds=time.perf_counter() - t0,
                    machine=machine,
                )
                atomic_write_json(path, res)
                results[(arm, seed)] = res
                last = res["curve"][-1]
                print(
                    f"{setting.name} {arm} seed {seed}: {last['env_steps']} steps, return {np.mean(last['returns']):.1f} "
                    f"({res['seconds']:.0f} s)",
                    flush=True,
                )
                _write_report(out, [*summaries, summarize(setting, results)], machine)
        summaries.append(summarize(setting, results))
    _write_report(out, summaries, machine)
    print(markdown(summaries))


if __name__ == "__main__":
    main()
