"""The rerun recording of a plan, read back: the tree's nodes and edges, the path, the steps."""

from __future__ import annotations

import json
import subprocess
import sys

import pyarrow as pa
from rerun.chunk import RrdReader

from tests.conftest import BUDGET, ROOT


def _columns(path):
    """entity path -> list of record batches of its chunks."""
    out: dict[str, list] = {}
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def _values(batches, column):
    vals = []
    for b in batches:
        col = b.column(b.schema.get_field_index(column))
        vals += pa.array(col).to_pylist()
    return vals


def test_the_rrd_of_a_plan_holds_its_tree_path_and_steps(tmp_path):
    rrd, plan_json = tmp_path / "c.rrd", tmp_path / "c.json"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "plan",
            str(ROOT / "configs/scenes/c.yaml"),
            "--times",
            "fixed",
            "--rrd",
            str(rrd),
            "--json",
            str(plan_json),
            "--max-expansions",
            str(BUDGET),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
    )
    plan = json.loads(plan_json.read_text())
    cols = _columns(rrd)
    nodes = {k: v for k, v in cols.items() if k.startswith("/tree/nodes/")}
    edges = {k: v for k, v in cols.items() if k.startswith("/tree/edges/")}
    assert len(nodes) == plan["stats"]["nodes_expanded"] + 1  # and the goal
    assert len(edges) == len(nodes) - 1  # a tree: every expanded node but the root has its parent edge
    ids = {str(x[0]) for v in nodes.values() for x in _values(v, "GraphNodes:node_ids")}
    for v in edges.values():
        for pairs in _values(v, "GraphEdges:edges"):
            for e in pairs:
                assert str(e["first"]) in ids and str(e["second"]) in ids
    path = [x for row in _values(cols["/tree/path"], "GraphNodes:node_ids") for x in row]
    assert len(path) == len(plan["search"]["actions"]) + 1  # the root and one node per action
    steps = _values(cols["/scene/hidden_poses"], "step")
    assert sorted(steps) == list(range(len(plan["search"]["actions"]) + 1))
