"""`reproduce --backend ray` on a cluster of several nodes (issue 14 item 6): the steps run on nodes other than
the orchestrator's and give the sequential run's files.

The cluster is Ray's own multi-node test cluster (``ray.cluster_utils.Cluster``): a head node with no CPUs
(the orchestrator's node, which can run no step) and two worker nodes of one CPU each, every one a separate
raylet with its own object store, as on separate machines that share a filesystem. So every step, and every
trajectory-optimization task a training sends to the cluster, must be scheduled on a worker node; the start-up
check pins a probe task to each node.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from smoothpolicy.cli import main
from smoothpolicy.reproduce import plan
from smoothpolicy.reproduce.runner import RESOURCE_FIELDS


def _argv(root: Path, *extra: str) -> list[str]:
    return ["reproduce", "veronica-cartpole", "--preset", "tiny", "--seeds", "0",
            "--runs", str(root / "runs"), "--reports", str(root / "rep"), *extra]  # fmt: skip


@pytest.fixture
def two_node_cluster():
    ray = pytest.importorskip("ray")
    cluster_utils = pytest.importorskip("ray.cluster_utils")
    if ray.is_initialized():  # another module's cluster
        ray.shutdown()
    cluster = cluster_utils.Cluster(
        initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False}
    )
    workers = [cluster.add_node(num_cpus=1) for _ in range(2)]
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False)
    try:
        yield ray, cluster, {w.node_id for w in workers}
    finally:
        ray.shutdown()
        cluster.shutdown()


@pytest.mark.slow
def test_steps_run_on_the_worker_nodes_and_give_the_sequential_files(
    tmp_path, capsys, two_node_cluster, run_comparison
):
    ray, cluster, worker_nodes = two_node_cluster
    head = ray.get_runtime_context().get_node_id()
    assert head not in worker_nodes and len(worker_nodes) == 2
    assert len([n for n in ray.nodes() if n["Alive"]]) == 3

    seq, ray_root = tmp_path / "seq", tmp_path / "ray"
    assert main(_argv(seq)) == 0
    assert main(_argv(ray_root, "--backend", "ray", "--address", cluster.address)) == 0
    capsys.readouterr()

    run_files, metric_rows = run_comparison
    a, b = run_files(seq), run_files(ray_root)
    assert a.keys() == b.keys() and any(k.name == "policy.pt" for k in a)
    assert not [k for k in a if a[k] != b[k] and k.name not in ("metrics.jsonl", "config.json")]
    for k in a:
        if k.name == "config.json":  # equal but for where the trajectory optimization ran
            ca, cb = json.loads(a[k]), json.loads(b[k])
            assert cb["config"]["backend"] == "ray"
            for c in (ca, cb):
                for f in RESOURCE_FIELDS:
                    c["config"].pop(f, None)
            assert ca == cb
        if k.name == "metrics.jsonl":
            assert metric_rows(a[k]) == metric_rows(b[k])

    p = plan("veronica-cartpole", "tiny", seeds=(0,), runs_root=ray_root / "runs", reports_root=ray_root / "rep",
             backend="ray", address=cluster.address)  # fmt: skip
    ran = [json.loads(step.record.read_text())["ran"] for step in p.steps]
    assert ran and all(r["backend"] == "ray" for r in ran)
    # no step on the orchestrator's (CPU-less) node: each ran on one of the two worker nodes
    assert {r["node"] for r in ran} <= worker_nodes, ({r["node"] for r in ran}, worker_nodes)
