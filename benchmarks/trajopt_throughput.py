"""Trajectory-optimization throughput: trajectories per second, cold and warm-started.

Compares, for kuka7-reach (T=200) and kuka3-reach (T=300):

(a) ``solve_many(workers=1)`` (in-process) against a bare loop of Crocoddyl BoxFDDP solves of the
    same problems, written here directly against Crocoddyl (the wrapper's overhead);
(b) a persistent 2-worker ``TrajoptPool`` against 1 worker (and a temporary pool, start-up included);
(c) the Ray backend on a local 2-CPU Ray instance against the local backend.

"cold" = cold start (constant state, gravity-compensating torques); "warm" = warm-started from the
cold solutions of the same problems (what an ADMM iteration does, with unchanged references).
Each figure is the best of ``--repeats`` runs; the configurations run round-robin within each
repeat so that they see the same machine conditions (the machine may be shared).

    python benchmarks/trajopt_throughput.py [--num 64] [--repeats 3] [--no-ray]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import SolverSettings, TrajoptPool, solve_many


def bare_crocoddyl(task, settings):
    """A hand-written Crocoddyl problem identical to trajopt's (no ADMM terms), and its solve loop."""
    import crocoddyl
    import pinocchio

    model = pinocchio.buildModelFromXML(task.robot_description())
    state = crocoddyl.StateMultibody(model)
    act = crocoddyl.ActuationModelFull(state)
    nv, nx = task.nv, task.nx
    lb, ub = task.control_limits
    goal_res = []

    def knot(terminal):
        costs = crocoddyl.CostModelSum(state, nv)
        w = np.asarray(task.terminal_state_weights if terminal else task.state_weights, dtype=float)
        r = crocoddyl.ResidualModelState(state, np.zeros(nx), nv)
        goal_res.append(r)
        costs.addCost(
            "goal", crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelWeightedQuad(w), r), 1.0
        )
        if not terminal:
            wu = np.asarray(task.control_weights, dtype=float)
            costs.addCost(
                "control",
                crocoddyl.CostModelResidual(
                    state,
                    crocoddyl.ActivationModelWeightedQuad(wu),
                    crocoddyl.ResidualModelControl(state, nv),
                ),
                1.0,
            )
        dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, act, costs)
        if not terminal:
            dam.u_lb, dam.u_ub = lb, ub
        return crocoddyl.IntegratedActionModelEuler(dam, 0.0 if terminal else task.dt)

    problem = crocoddyl.ShootingProblem(np.zeros(nx), [knot(False) for _ in range(task.T)], knot(True))
    problem.nthreads = 1
    solver = crocoddyl.SolverBoxFDDP(problem)
    solver.th_stop = settings.th_stop
    data = model.createData()

    def solve_all(x0s, goals, warm=None):
        X = np.empty((len(x0s), task.T + 1, nx))
        U = np.empty((len(x0s), task.T, task.nu))
        costs = np.empty(len(x0s))
        for i, (x0, g) in enumerate(zip(x0s, goals)):
            problem.x0 = x0
            xg = np.concatenate([g, np.zeros(nv)])
            for r in goal_res:
                r.reference = xg
            if warm is None:
                u = np.clip(pinocchio.computeGeneralizedGravity(model, data, x0[: task.nq]), lb, ub)
                xs, us = [x0] * (task.T + 1), [u] * task.T
            else:
                xs, us = list(warm[0][i]), list(warm[1][i])
            solver.solve(xs, us, settings.max_iter, False, settings.init_reg)
            X[i], U[i], costs[i] = np.array(solver.xs), np.array(solver.us), solver.cost
        return X, U, costs

    return solve_all


def _spin(n):
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def parallel_ceiling(n=4_000_000, repeats=3):
    """Control: speed-up of 2 processes over 1 on the same pure-Python work (what the machine allows now)."""
    import multiprocessing as mp

    best1 = best2 = float("inf")
    with mp.get_context("spawn").Pool(2) as p:
        p.map(_spin, [10, 10])
        for _ in range(repeats):
            t = time.perf_counter()
            _spin(n)
            _spin(n)
            best1 = min(best1, time.perf_counter() - t)
            t = time.perf_counter()
            p.map(_spin, [n, n])
            best2 = min(best2, time.perf_counter() - t)
    return best1 / best2


def _worker_cpu(pool):
    """CPU seconds used so far by the pool's worker processes (from /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for w in pool._workers:
        with open(f"/proc/{w.proc.pid}/stat") as fh:
            parts = fh.read().rsplit(")", 1)[1].split()
        total += (int(parts[11]) + int(parts[12])) / tick
    return total


def measure(name, args, settings):
    """All figures of one task (a dict): every configuration once per repeat, round-robin, best kept."""
    task = make_task(name)
    rng = np.random.default_rng(0)
    x0s, goals = task.sample_initial_states(args.num, rng), task.sample_goals(args.num, rng)
    bare = bare_crocoddyl(task, settings)
    Xb, Ub, cb = bare(x0s, goals)  # build/warm-up, and the warm-start data of the bare loop
    res1 = solve_many(task, x0s, goals, workers=1)  # build the in-process problem
    assert np.allclose(res1.costs, cb, rtol=1e-9), "the bare loop solves a different problem"
    pool = TrajoptPool(2)
    solve_many(task, x0s[:4], goals[:4], pool=pool)  # start the workers, build their problems
    ray = None
    if not args.no_ray:
        import ray

        if not ray.is_initialized():
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        solve_many(task, x0s[:4], goals[:4], backend="ray")  # warm the Ray workers
    configs = {
        "bare_cold": lambda: bare(x0s, goals),
        "bare_warm": lambda: bare(x0s, goals, (Xb, Ub)),
        "w1_cold": lambda: solve_many(task, x0s, goals, workers=1),
        "w1_warm": lambda: solve_many(task, x0s, goals, workers=1, warm_start=res1),
        "w2_cold": lambda: solve_many(task, x0s, goals, pool=pool),
        "w2_warm": lambda: solve_many(task, x0s, goals, pool=pool, warm_start=res1),
    }
    if ray is not None:
        configs["ray_cold"] = lambda: solve_many(task, x0s, goals, backend="ray")
        configs["ray_warm"] = lambda: solve_many(task, x0s, goals, backend="ray", warm_start=res1)
    best = dict.fromkeys(configs, float("inf"))
    cpu = dict.fromkeys(["w1_cold", "w2_cold"], float("inf"))
    for _ in range(args.repeats):
        for key, fn in configs.items():
            c0, w0 = time.process_time(), _worker_cpu(pool)
            t = time.perf_counter()
            out = fn()
            dt = time.perf_counter() - t
            if dt < best[key]:
                best[key] = dt
                if key in cpu:
                    cpu[key] = (time.process_time() - c0) + (_worker_cpu(pool) - w0)
            if key.startswith(("w2", "ray")):
                assert np.array_equal(out.X, res1.X) or "warm" in key
    pool.close()
    t = time.perf_counter()
    solve_many(task, x0s, goals, workers=2)  # temporary pool: process start-up included
    row = {k: args.num / v for k, v in best.items()}
    row.update(
        task=name,
        T=task.T,
        w2_tmp_cold=args.num / (time.perf_counter() - t),
        iters=float(res1.iterations.mean()),
        cpu_ms_w1=1e3 * cpu["w1_cold"] / args.num,
        cpu_ms_w2=1e3 * cpu["w2_cold"] / args.num,
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num", type=int, default=64, help="problems per measurement")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    ap.add_argument("--tasks", default="kuka7-reach,kuka3-reach")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray measurements")
    args = ap.parse_args()
    settings = SolverSettings()
    rows = []
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; N={args.num}")
    print("load average at start (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    for name in args.tasks.split(","):
        rows.append(measure(name, args, settings))

    print()
    print("trajectories per second (best of repeats); overhead = bare / ours - 1; speed-up = 2 workers / 1")
    head = "| task (T) | start | bare Crocoddyl loop | solve_many 1 worker | overhead | 2 workers (pool) | speed-up |"
    if not args.no_ray:
        head += " Ray 2 CPUs | Ray / local 2 |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        for start in ("cold", "warm"):
            line = (
                f"| {r['task']} ({r['T']}) | {start} | {r[f'bare_{start}']:.1f} | {r[f'w1_{start}']:.1f} | "
                f"{100 * (r[f'bare_{start}'] / r[f'w1_{start}'] - 1):+.1f}% | {r[f'w2_{start}']:.1f} | "
                f"{r[f'w2_{start}'] / r[f'w1_{start}']:.2f}x |"
            )
            if not args.no_ray:
                line += f" {r[f'ray_{start}']:.1f} | {r[f'ray_{start}'] / r[f'w2_{start}']:.2f}x |"
            print(line)
    print("load average at end (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    print(
        f"control: 2 processes / 1 process on pure-Python work, same machine now: {parallel_ceiling():.2f}x"
    )
    for r in rows:
        print(
            f"{r['task']}: mean BoxFDDP iterations (cold) {r['iters']:.1f}; "
            f"2 workers with a temporary pool (process start-up included): {r['w2_tmp_cold']:.1f} traj/s; "
            f"CPU ms per trajectory (cold, best run): 1 worker {r['cpu_ms_w1']:.1f}, 2 workers {r['cpu_ms_w2']:.1f}"
        )


if __name__ == "__main__":
    main()
