"""Max-flow (networkx), flow cleaning and decomposition into paths, and the objective (34) (dB of margin)."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import networkx as nx
import numpy as np

PathFlow = tuple[tuple[int, ...], float]  # (UAV node indices 1..M in order base → target, flow)


def tolerance(cap: np.ndarray) -> float:
    """Numerical zero for flows on graphs with capacities cap (relative to the largest capacity)."""
    return 1e-9 * max(1.0, float(cap.max(initial=0.0)))


def max_flow(cap: np.ndarray, nodes: Sequence[int] | None = None) -> tuple[float, np.ndarray]:
    """Max-flow value and edge flows (K, K) from node 0 to node K−1 of capacity matrix cap (networkx).

    nodes, when given, restricts the graph to those UAV nodes (plus base and target).
    """
    k = cap.shape[0]
    g = nx.DiGraph()
    g.add_nodes_from((0, k - 1))
    keep = np.zeros(k, dtype=bool)
    keep[[0, k - 1]] = True
    if nodes is None:
        keep[:] = True
    else:
        keep[list(nodes)] = True
    src, dst = np.nonzero((cap > 0) & keep[:, None] & keep[None, :])
    g.add_weighted_edges_from(
        zip(src.tolist(), dst.tolist(), cap[src, dst].tolist(), strict=True), weight="capacity"
    )
    value, fd = nx.maximum_flow(g, 0, k - 1, capacity="capacity")
    flow = np.zeros_like(cap, dtype=np.float64)
    for u, row in fd.items():
        for v, f in row.items():
            flow[u, v] = f
    return float(value), flow


def cancel_opposite(flow: np.ndarray) -> np.ndarray:
    """Edge flows with opposite flows on every UAV pair cancelled (same value, one direction per pair)."""
    both = np.minimum(flow, flow.T)
    return flow - both


def decompose(flow: np.ndarray, tol: float) -> list[PathFlow]:
    """Paths of a flow from node 0 to node K−1 with their flows; cycles are cancelled and dropped.

    Each step follows the widest positive edge out of the current node (deterministic).
    """
    f = np.where(flow > tol, flow, 0.0)
    k = f.shape[0]
    t = k - 1
    paths: list[PathFlow] = []
    for _ in range(k * k + 1):
        if f[0].max(initial=0.0) <= tol:
            break
        stack = [0]
        pos = {0: 0}
        while stack[-1] != t:
            u = stack[-1]
            v = int(np.argmax(f[u]))
            if f[u, v] <= tol:  # dead end from rounding: drop the residue into u
                f[stack[-2], u] = 0.0
                break
            if v in pos:  # a cycle: cancel it and go on from its start
                cyc = [*stack[pos[v] :], v]
                b = min(f[a, c] for a, c in itertools.pairwise(cyc))
                for a, c in itertools.pairwise(cyc):
                    f[a, c] = 0.0 if f[a, c] - b <= tol else f[a, c] - b
                for n in stack[pos[v] + 1 :]:
                    del pos[n]
                stack = stack[: pos[v] + 1]
                continue
            pos[v] = len(stack)
            stack.append(v)
        else:
            b = min(f[a, c] for a, c in itertools.pairwise(stack))
            for a, c in itertools.pairwise(stack):
                f[a, c] = 0.0 if f[a, c] - b <= tol else f[a, c] - b
            paths.append((tuple(stack[1:-1]), float(b)))
    return paths


def path_edges(uavs: Sequence[int], k: int) -> list[tuple[int, int]]:
    """Edges (node indices) of the chain base → uavs → target in a graph of k nodes."""
    nodes = [0, *uavs, k - 1]
    return list(itertools.pairwise(nodes))


def paths_to_flow(paths: Sequence[PathFlow], k: int) -> np.ndarray:
    """Edge flows (k, k) of a set of paths."""
    f = np.zeros((k, k))
    for uavs, val in paths:
        for a, b in path_edges(uavs, k):
            f[a, b] += val
    return f


def objective(flows: Sequence[float] | np.ndarray) -> float:
    """(34)/(36): total flow minus the pairwise absolute differences of the targets' flows."""
    f = np.asarray(flows, dtype=np.float64)
    if f.size == 0:
        return 0.0
    return float(f.sum() - np.abs(f[:, None] - f[None, :]).sum() / 2.0)
