"""Per-iteration statistics of one short TRPO run, ours or sb3-contrib's (issue 17, TRPO parity: what
differs outside the update). Prints one JSON row per iteration and writes OUT/rows.json.

    OMP_NUM_THREADS=1 python benchmarks/trpo_parity_trace.py ARM SEED ITERATIONS OUT [FIELD=VALUE ...]

ARM: ``sb3`` (:func:`trpo.sb3_reference` of the quick Hopper-v5 preset), ``ours`` (the quick preset) or
``ours-sb3`` (with :data:`trpo.SB3_MATCHING`); FIELD=VALUE overrides a :class:`TRPOConfig` field of our
arms. Rows: mean return / length of the episodes completed in the batch, the policy's mean std before
and after the update, the KL of the step, the observation normalizer's mean |mean| and mean std. For a
``while_sampling`` run also: how far V(s_{t+1}) with s_{t+1} normalized by the end-of-batch statistics
(what the loop used before the fix) is from V of s_{t+1} as the policy saw it at step t + 1 (sb3's),
inside episodes (``vnext_mismatch_*``), beside the TD residuals' RMS (``delta_rms``), and the
correlation of the two GAE advantages (``adv_corr``). To see the batch, it wraps
``trpo.sample_actions`` (a diagnostic, not a pattern).
"""

import json
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from smoothpolicy.algorithms import trpo

torch.set_num_threads(1)

arm, seed, iters, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), Path(sys.argv[4])
extra = dict(a.split("=", 1) for a in sys.argv[5:])
cfg = replace(
    trpo.trpo_preset("quick", "Hopper-v5", seed=seed), iterations=iters, eval_every=10**6, eval_episodes=1
)
rows = []
t0 = time.time()
if arm == "sb3":
    from stable_baselines3.common.callbacks import BaseCallback

    model, env = trpo.sb3_reference(cfg, seed=seed)

    class CB(BaseCallback):
        def _on_rollout_start(self):
            self.eps = []
            lv = dict(self.model.logger.name_to_value)
            if rows:
                rows[-1].update(
                    kl=lv.get("train/kl_divergence_loss"),
                    std_after=lv.get("train/std"),
                    ls=lv.get("train/is_line_search_success"),
                    ev=lv.get("train/explained_variance"),
                )

        def _on_step(self):
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.eps.append((info["episode"]["r"], info["episode"]["l"]))
            return True

        def _on_rollout_end(self):
            r = np.array(self.eps)
            rows.append(
                dict(
                    it=len(rows) + 1,
                    ret=float(r[:, 0].mean()),
                    len=float(r[:, 1].mean()),
                    n=len(r),
                    rms_mean=float(np.abs(env.obs_rms.mean).mean()),
                    rms_std=float(np.sqrt(env.obs_rms.var).mean()),
                    std=float(model.policy.log_std.exp().mean()),
                )
            )
            print(json.dumps(rows[-1]), flush=True)

    cb = CB()
    model.learn(total_timesteps=cfg.batch_size * iters, callback=cb)
    cb._on_rollout_start()
else:
    if arm == "ours-sb3":
        cfg = trpo.sb3_matching(cfg)
    cfg = replace(
        cfg,
        **{
            k: (type(getattr(cfg, k))(v) if not isinstance(getattr(cfg, k), str) else v)
            for k, v in extra.items()
        },
    )
    print(cfg, flush=True)
    from smoothpolicy.runs import RunFolder

    captured = {}
    orig = trpo.sample_actions

    def sa(policy, gen, seen=None, *a, **k):
        captured["seen"] = seen
        return orig(policy, gen, seen, *a, **k)

    trpo.sample_actions = sa

    class H(trpo.TRPOHooks):
        def setup(self, policy, value, gen):
            self.policy, self.value = policy, value

        def reward(self, batch, obs):
            seen = captured.get("seen")
            row = dict(
                it=len(rows) + 1,
                ret=float(batch.episode_returns.mean()),
                len=float(batch.episode_lengths.mean()),
                n=len(batch.episode_returns),
            )
            if seen:
                with torch.no_grad():
                    f = trpo.seen_features(seen, batch.obs)
                    v = self.value(f).squeeze(-1).double().numpy()
                    vn = (
                        self.value(self.policy.features(torch.as_tensor(batch.next_obs, dtype=torch.float32)))
                        .squeeze(-1)
                        .double()
                        .numpy()
                    )
                inter = ~batch.end
                idx = np.nonzero(inter)[0]
                d = vn[idx] - v[idx + 1]  # V(next obs, end-of-batch stats) - V(next obs as seen at t+1)
                delta = batch.reward + cfg.gamma * vn * (1 - batch.terminated) - v
                adv_old, _ = trpo.gae(
                    batch.reward, v, vn, batch.terminated, batch.end, cfg.gamma, cfg.gae_lambda
                )
                vn2 = vn.copy()
                vn2[idx] = v[idx + 1]
                adv_new, _ = trpo.gae(
                    batch.reward, v, vn2, batch.terminated, batch.end, cfg.gamma, cfg.gae_lambda
                )
                row.update(
                    vnext_mismatch_mean=float(d.mean()),
                    vnext_mismatch_rms=float(np.sqrt((d**2).mean())),
                    delta_rms=float(np.sqrt((delta**2).mean())),
                    v_mean=float(v.mean()),
                    adv_corr=float(np.corrcoef(adv_old, adv_new)[0, 1]),
                    adv_diff_over_std=float((adv_old - adv_new).std() / adv_new.std()),
                )
            nz = self.policy.normalizer
            row.update(
                rms_mean=float(nz.mean.abs().mean()),
                rms_std=float(nz.var.sqrt().mean()),
                std=float(self.policy.net.std().mean()),
            )
            self.row = row
            return batch.reward

        def after_update(self, batch, obs, step):
            self.row.update(
                kl=step.kl, frac=step.step_fraction, std_after=float(self.policy.net.std().mean())
            )
            rows.append(self.row)
            print(json.dumps(self.row), flush=True)
            return {}

    run = RunFolder(out / "run", "trpo", asdict(cfg), resume=False, meta={"device": "cpu"})
    trpo.train_with_hooks(cfg, run, H(), progress=False)
out.mkdir(parents=True, exist_ok=True)
(out / "rows.json").write_text(
    json.dumps({"arm": arm, "seed": seed, "extra": extra, "rows": rows, "seconds": time.time() - t0})
)
print("seconds", time.time() - t0)
