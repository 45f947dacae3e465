"""Does the CPU kernel path change GAIL's or the expert's training? (issue 17: the imitators' training is not
bitwise reproducible across two machines, RESULTS.md, HalfCheetah.)

Trains the same 3-iteration HalfCheetah runs — GAIL (seed 5, the reported demonstrations) and the quick
TRPO expert (seed 0) — once per setting of the environment variables that choose PyTorch's CPU kernels, and
compares every run's last policy with the run under this machine's defaults, tensor by tensor:

- ``ATEN_CPU_CAPABILITY`` = ``avx512`` (this machine's default), ``avx2``, ``default`` (no SIMD): ATen's own
  vectorized kernels (elementwise ops, reductions, softplus/log-sigmoid, tanh);
- ``MKL_CBWR`` = ``AVX2``, ``COMPATIBLE``: the code path of MKL's GEMM (the linear layers).

    # what wrote docs/reproduce/kernel-paths (2026-12-25, AMD EPYC 2-core VM; --demos: spacil-halfcheetah's)
    OMP_NUM_THREADS=1 python experiments/spacil/kernel_paths.py --runs runs/kpaths --out runs/kpaths-report
    # only compare folders trained before (same names), training nothing
    python experiments/spacil/kernel_paths.py --runs runs/kpaths --out OUT --compare-only

Writes ``OUT/kernel-paths.json`` (per run: the setting, equal or the largest absolute difference of any
weight, the first iteration whose logged discriminator loss or KL differs) and ``OUT/report.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import torch

from smoothpolicy.reproduce.process import machine
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

# (folder name, environment variables); the first of each kind is the reference
SETTINGS: tuple[tuple[str, dict[str, str]], ...] = (
    ("avx512", {"ATEN_CPU_CAPABILITY": "avx512"}),
    ("avx2", {"ATEN_CPU_CAPABILITY": "avx2"}),
    ("default", {"ATEN_CPU_CAPABILITY": "default"}),
    ("mkl-AVX2", {"MKL_CBWR": "AVX2"}),
    ("mkl-COMPATIBLE", {"MKL_CBWR": "COMPATIBLE"}),
)


def _commands(kind: str, demos: str, out: Path) -> list[str]:
    if kind == "gail":
        return ["train", "gail", "--env", "HalfCheetah-v5", "--demos", demos, "--preset", "quick",
                "--iterations", "3", "--seed", "5", "--final-eval-episodes", "2", "--j-trajectories", "2",
                "--out", str(out), "--no-progress"]  # fmt: skip
    return ["expert", "--env", "HalfCheetah-v5", "--preset", "quick", "--iterations", "3", "--seed", "0",
            "--out", str(out), "--no-progress"]  # fmt: skip


def _weights(run: Path) -> dict[str, torch.Tensor]:
    def flat(d: dict, pre: str = ""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flat(v, pre + k + ".")
            elif torch.is_tensor(v) and v.dtype.is_floating_point:
                yield pre + k, v

    return dict(flat(torch.load(run / "policy-last.pt", weights_only=True)))


def _metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]


def compare(ref: Path, run: Path) -> dict:
    """Equal weights, or the largest absolute difference; the first iteration whose loss or KL differs."""
    a, b = _weights(ref), _weights(run)
    if a.keys() != b.keys():
        raise SystemExit(f"{run}: its policy's tensors are not {ref}'s")
    diff = max((a[k] - b[k]).abs().max().item() for k in a)
    first = None
    for x, y in zip(_metrics(ref), _metrics(run)):
        if any(x.get(k) != y.get(k) for k in ("disc_loss", "kl", "value_loss", "surrogate_after")):
            first = x["iteration"]
            break
    return {
        "weights_equal": diff == 0.0,
        "max_abs_weight_difference": diff,
        "first_differing_iteration": first,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--demos", default="runs/reproduce/spacil-halfcheetah/quick/halfcheetah-demos.npz")
    p.add_argument("--runs", type=Path, default=Path("runs/kpaths"))
    p.add_argument("--out", type=Path, required=True)
    p.add_argument(
        "--compare-only", action="store_true", help="train nothing; compare the folders under --runs"
    )
    args = p.parse_args(argv)
    if not args.compare_only and not Path(args.demos).is_file():
        print(
            f"--demos: {args.demos!r} is not a file; make it with `smoothpolicy demos` (spacil-halfcheetah)",
            file=sys.stderr,
        )
        return 2
    rows = []
    for kind in ("gail", "expert"):
        for name, env in SETTINGS:
            run = args.runs / f"{kind}-{name}"
            if not args.compare_only and not (run / "policy-last.pt").is_file():
                print(f"training {run} with {env}", flush=True)
                subprocess.run(["smoothpolicy", *_commands(kind, args.demos, run)], check=True,
                               env={**os.environ, "OMP_NUM_THREADS": "1", **env})  # fmt: skip
            if not (run / "policy-last.pt").is_file():
                print(f"{run}: not trained, skipped", flush=True)
                continue
            ref = args.runs / f"{kind}-{SETTINGS[0][0]}"
            rows.append({"kind": kind, "setting": env, "run": run.name, **compare(ref, run)})
    record = {
        "machine": {
            **machine(),
            "torch": torch.__version__,
            "default_capability": torch.backends.cpu.get_cpu_capability(),
        },
        "reference": {k: f"{k}-{SETTINGS[0][0]}" for k in ("gail", "expert")},
        "rows": rows,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "kernel-paths.json", record)
    lines = ["# CPU kernel paths and training (3 HalfCheetah iterations)", "",
             f"Machine: {record['machine']}. Reference: each kind's `{SETTINGS[0][0]}` run.", "",
             "| run | setting | last policy vs reference | first iteration whose logged loss/KL differs |",
             "|---|---|---|---|"]  # fmt: skip
    for r in rows:
        eq = "equal" if r["weights_equal"] else f"max abs difference {r['max_abs_weight_difference']:.3g}"
        lines.append(f"| {r['run']} | {r['setting']} | {eq} | {r['first_differing_iteration'] or '–'} |")
    atomic_write_bytes(args.out / "report.md", ("\n".join(lines) + "\n").encode())
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
