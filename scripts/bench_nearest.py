"""Nearest-node queries of a growing RRT* tree: networkx graph vs a KD-tree vs our bucket grid.

    scripts/bench_nearest.py [--sizes 1000,5000,20000]

The paper kept its tree in a networkx graph; finding the nearest node then means visiting every
node. Prints the cost of one query [us] for each way of holding a tree of that many nodes spread
over 30 m x 30 m.
"""

from __future__ import annotations

import argparse
import math
import sys
import timeit

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from agents.tree import Tree


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", default="1000,5000,20000")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    print("| nodes | networkx graph (scan of node attributes) | scipy cKDTree "
          "| KD-tree + recent nodes (ours) |")
    print("|---|---|---|---|")
    for n in (int(v) for v in args.sizes.split(",")):
        pts = rng.uniform(0, 30, (n, 2))
        graph = nx.Graph()
        for i, (x, y) in enumerate(pts):
            graph.add_node(i, pos=(x, y))
        tree = Tree()
        for x, y in pts:
            tree.add(float(x), float(y), 0 if tree.xs else -1, 0.0)
        kd = cKDTree(pts)
        queries = rng.uniform(0, 30, (200, 2)).tolist()

        def by_graph(graph=graph, queries=queries) -> None:
            for qx, qy in queries[:20]:
                min(graph.nodes(data="pos"), key=lambda d: math.dist(d[1], (qx, qy)))

        def by_kd(kd=kd, queries=queries) -> None:
            for q in queries:
                kd.query(q)

        def by_buckets(tree=tree, queries=queries) -> None:
            for qx, qy in queries:
                tree.nearest(qx, qy)

        t_graph = min(timeit.repeat(by_graph, number=1, repeat=3)) / 20 * 1e6
        t_kd = min(timeit.repeat(by_kd, number=1, repeat=3)) / len(queries) * 1e6
        t_b = min(timeit.repeat(by_buckets, number=1, repeat=3)) / len(queries) * 1e6
        print(f"| {n} | {t_graph:,.0f} us | {t_kd:.1f} us | {t_b:.1f} us |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
