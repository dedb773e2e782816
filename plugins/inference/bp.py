"""Belief propagation on discrete pairwise Markov networks (engine-independent).

A network has nodes with state sets of different sizes ``K_i``, a log evidence vector per node
(``log P(x_i|s_i)``) and a log compatibility matrix per edge (``log P_ij(s_i, s_j)``, ``K_i × K_j``).
Messages live in log space and are normalised after every update; each update is one vectorised
``K_i × K_j`` reduction, so Python loops run over edges and iterations only, never over states.

References
----------
.. [1] J. Gao and J. Shi, "Multiple Frame Motion Inference Using Belief Propagation", FG 2004,
   Eqs. (13)-(14).
.. [2] J. S. Yedidia, W. T. Freeman and Y. Weiss, "Generalized Belief Propagation", NIPS 2001.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Mode = Literal["sum", "max"]
Schedule = Literal["flooding", "sequential", "tree"]

_TINY = np.finfo(np.float64).tiny


@dataclass(frozen=True)
class PairwiseMarkovNetwork:
    """A discrete pairwise Markov network.

    Parameters
    ----------
    log_unary : sequence of ndarray
        Per node ``i`` a vector of ``K_i`` log evidences ``log P(x_i|s_i)`` (``-inf`` forbids a state).
    edges : sequence of (int, int)
        Undirected edges ``(i, j)``, each at most once.
    log_pairwise : sequence of ndarray
        Per edge a ``K_i × K_j`` matrix ``log P_ij(s_i, s_j)``, rows indexed by the edge's first node.
    """

    log_unary: Sequence[np.ndarray]
    edges: Sequence[tuple[int, int]]
    log_pairwise: Sequence[np.ndarray]
    neighbours: tuple[tuple[int, ...], ...] = field(init=False, repr=False)
    sizes: tuple[int, ...] = field(init=False, repr=False)
    components: tuple[tuple[int, ...], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        unary = tuple(np.asarray(u, dtype=np.float64) for u in self.log_unary)
        pairwise = tuple(np.asarray(p, dtype=np.float64) for p in self.log_pairwise)
        edges = tuple((int(i), int(j)) for i, j in self.edges)
        if len(edges) != len(pairwise):
            raise ValueError(f"{len(edges)} edges but {len(pairwise)} pairwise matrices")
        seen: set[frozenset[int]] = set()
        neighbours: list[list[int]] = [[] for _ in unary]
        for (i, j), table in zip(edges, pairwise, strict=True):
            if i == j or not (0 <= i < len(unary) and 0 <= j < len(unary)):
                raise ValueError(f"edge ({i}, {j}) does not join two distinct nodes")
            if frozenset((i, j)) in seen:
                raise ValueError(f"edge ({i}, {j}) appears twice")
            if table.shape != (len(unary[i]), len(unary[j])):
                raise ValueError(
                    f"edge ({i}, {j}) has a {table.shape} matrix, expected "
                    f"{(len(unary[i]), len(unary[j]))}"
                )
            seen.add(frozenset((i, j)))
            neighbours[i].append(j)
            neighbours[j].append(i)
        for i, u in enumerate(unary):
            if u.ndim != 1 or len(u) == 0:
                raise ValueError(f"node {i} needs a non-empty 1-D evidence vector")
        object.__setattr__(self, "log_unary", unary)
        object.__setattr__(self, "log_pairwise", pairwise)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "neighbours", tuple(tuple(n) for n in neighbours))
        object.__setattr__(self, "sizes", tuple(len(u) for u in unary))
        object.__setattr__(self, "components", _components(self))

    @property
    def n_nodes(self) -> int:
        return len(self.log_unary)

    def is_forest(self) -> bool:
        """Whether the graph has no loops (then the tree schedule is exact)."""
        return len(self.edges) == self.n_nodes - len(self.components)

    def log_score(self, configuration: Sequence[int]) -> float:
        """The unnormalised log probability ``Σ log P(x_i|s_i) + Σ log P_ij(s_i, s_j)`` of a state
        per node."""
        states = [int(s) for s in configuration]
        total = sum(float(u[s]) for u, s in zip(self.log_unary, states, strict=True))
        for (i, j), table in zip(self.edges, self.log_pairwise, strict=True):
            total += float(table[states[i], states[j]])
        return total


@dataclass
class BeliefPropagationResult:
    """What :func:`belief_propagation` found.

    ``log_beliefs[i]`` is the normalised log belief of node ``i`` (its marginal for ``mode="sum"``,
    its max-marginal for ``mode="max"``); ``history[i]`` holds, for each recorded node, the beliefs
    (probabilities) before the first iteration and after each one, ``(iterations + 1) × K_i``.
    """

    log_beliefs: list[np.ndarray]
    iterations: int
    converged: bool
    residual: float
    log_messages: dict[tuple[int, int], np.ndarray]
    history: dict[int, np.ndarray]
    mode: Mode

    @property
    def beliefs(self) -> list[np.ndarray]:
        return [np.exp(b) for b in self.log_beliefs]


def _rescale(log_values: np.ndarray) -> np.ndarray:
    """A message scaled so that its largest entry is 1 (log 0): Eq. (13)'s α, chosen cheaply."""
    top = log_values.max()
    if not top > -np.inf:  # also catches NaN
        raise ValueError("a message has no state with non-zero probability")
    return log_values - top


def _normalise(log_values: np.ndarray) -> np.ndarray:
    top = log_values.max()
    if not top > -np.inf:  # also catches NaN
        raise ValueError("a message or belief has no state with non-zero probability")
    return log_values - (top + np.log(np.exp(log_values - top).sum()))


class _DirectedEdge:
    """One direction ``src → dst`` of an edge, with its matrix prepared for the chosen mode."""

    __slots__ = ("src", "dst", "log_table", "scaled_table", "row_max")
    scaled_table: np.ndarray | None

    def __init__(self, src: int, dst: int, log_table: np.ndarray, mode: Mode, reused: bool) -> None:
        self.src, self.dst = src, dst
        self.log_table = log_table
        self.scaled_table = None
        if mode == "sum" and reused:
            # Σ_i exp(v_i + A_ij) = exp(c) Σ_i exp(v_i + r_i - c) exp(A_ij - r_i): a mat-vec on a
            # table scaled per row, so no row underflows and no exp is taken per iteration.
            row_max = np.max(log_table, axis=1)
            row_max = np.where(np.isfinite(row_max), row_max, 0.0)
            self.row_max = row_max
            self.scaled_table = np.exp(log_table - row_max[:, None])

    def send(self, log_input: np.ndarray, mode: Mode) -> np.ndarray:
        """``log m_src→dst`` from the source's evidence times its other incoming messages."""
        if mode == "max":
            return _rescale((self.log_table + log_input[:, None]).max(axis=0))
        if self.scaled_table is None:
            # Sent once (tree schedule): a direct log-sum-exp costs less than preparing the table.
            joint = self.log_table + log_input[:, None]
            top = joint.max(axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                message = np.log(np.exp(joint - top).sum(axis=0)) + top
            # A state no source state can reach (all -inf: NaN above) gets probability 0.
            message[np.isneginf(top)] = -np.inf
            return _rescale(message)
        shifted = log_input + self.row_max
        top = float(np.max(shifted))
        if not np.isfinite(top):
            raise ValueError(f"node {self.src} has no state with non-zero probability")
        summed = np.exp(shifted - top) @ self.scaled_table
        return _rescale(np.log(np.maximum(summed, _TINY)) + top)


def _components(network: PairwiseMarkovNetwork) -> tuple[tuple[int, ...], ...]:
    """Connected components, each in breadth-first order from its lowest-numbered node."""
    seen = np.zeros(network.n_nodes, dtype=bool)
    components = []
    for root in range(network.n_nodes):
        if seen[root]:
            continue
        order, queue = [], deque([root])
        seen[root] = True
        while queue:
            node = queue.popleft()
            order.append(node)
            for other in network.neighbours[node]:
                if not seen[other]:
                    seen[other] = True
                    queue.append(other)
        components.append(tuple(order))
    return tuple(components)


def _tree_parents(network: PairwiseMarkovNetwork) -> tuple[list[int], list[int]]:
    """Breadth-first order of every node (roots first per component) and each node's parent
    (``-1`` for roots)."""
    parent = [-1] * network.n_nodes
    order: list[int] = []
    for component in network.components:
        placed = {component[0]}
        for node in component:
            for other in network.neighbours[node]:
                if other not in placed:
                    placed.add(other)
                    parent[other] = node
        order.extend(component)
    return order, parent


def belief_propagation(
    network: PairwiseMarkovNetwork,
    *,
    mode: Mode = "sum",
    schedule: Schedule = "flooding",
    max_iterations: int = 50,
    tolerance: float = 1e-6,
    damping: float = 0.0,
    record: Sequence[int] = (),
) -> BeliefPropagationResult:
    """Run sum-product or max-product belief propagation.

    Implements Eq. (13) of Gao & Shi,
    ``m_ij(s_j) = α Σ_{s_i} P_ij(s_i,s_j) P(x_i|s_i) Π_{k∈N(i)\\j} m_ki(s_i)`` (``max`` in place of
    ``Σ`` for max-product), and Eq. (14), ``b_i(s_i) = α P(x_i|s_i) Π_{k∈N(i)} m_ki(s_i)``, with
    every message starting at 1.

    Parameters
    ----------
    network : PairwiseMarkovNetwork
        The model.
    mode : {"sum", "max"}
        Sum-product (marginals) or max-product (max-marginals).
    schedule : {"flooding", "sequential", "tree"}
        ``flooding`` updates every message from the previous iteration's messages until the
        largest change of a message (as probabilities) is below ``tolerance``; it is loopy BP on a
        graph with loops. ``sequential`` updates messages in place, each iteration sweeping the
        nodes in reverse breadth-first order and then forward, so evidence crosses the whole graph
        in one iteration (on a forest the first iteration is exact); same stopping rule. ``tree``
        runs one pass from the leaves to a root and one back, which is exact on a forest in
        ``iterations == 1``; it refuses a graph with loops.
    max_iterations : int
        Flooding iterations at most.
    tolerance : float
        Convergence threshold on the largest change of a message normalised to sum 1.
    damping : float
        ``0 ≤ damping < 1``: flooding mixes ``damping`` of the previous message into each new one
        (in the probability domain), which helps loopy BP settle.
    record : sequence of int
        Nodes whose beliefs are kept after every iteration (paper Fig. 7(c)).

    Returns
    -------
    BeliefPropagationResult

    Examples
    --------
    >>> import numpy as np
    >>> net = PairwiseMarkovNetwork(
    ...     [np.log([0.5, 0.5]), np.log([0.9, 0.1])], [(0, 1)], [np.log([[0.9, 0.1], [0.1, 0.9]])]
    ... )
    >>> result = belief_propagation(net, schedule="tree")
    >>> np.round(result.beliefs[0], 3)
    array([0.82, 0.18])
    """
    if not 0.0 <= damping < 1.0:
        raise ValueError(f"damping must be in [0, 1), got {damping}")
    if schedule in ("flooding", "sequential"):
        return _batched(network, mode, max_iterations, tolerance, damping, record, schedule)
    if schedule != "tree":
        raise ValueError(f"unknown schedule {schedule!r}")
    directed: dict[tuple[int, int], _DirectedEdge] = {}
    for (i, j), table in zip(network.edges, network.log_pairwise, strict=True):
        directed[(i, j)] = _DirectedEdge(i, j, table, mode, reused=schedule != "tree")
        directed[(j, i)] = _DirectedEdge(j, i, table.T, mode, reused=schedule != "tree")
    messages = {key: np.zeros(network.sizes[key[1]]) for key in directed}
    unary = network.log_unary

    def beliefs_now() -> list[np.ndarray]:
        return [
            _normalise(unary[i] + sum((messages[(k, i)] for k in network.neighbours[i]), 0.0))
            for i in range(network.n_nodes)
        ]

    history: dict[int, list[np.ndarray]] = {i: [] for i in record}

    def keep(beliefs: list[np.ndarray]) -> None:
        for i in record:
            history[i].append(np.exp(beliefs[i]))

    if record:
        keep(beliefs_now())

    if schedule == "tree":
        if not network.is_forest():
            raise ValueError("the tree schedule needs a graph without loops; use 'flooding'")
        order, parent = _tree_parents(network)

        def send(src: int, dst: int) -> None:
            incoming = unary[src] + sum(
                (messages[(k, src)] for k in network.neighbours[src] if k != dst), 0.0
            )
            messages[(src, dst)] = directed[(src, dst)].send(incoming, mode)

        for node in reversed(order):
            if parent[node] >= 0:
                send(node, parent[node])
        for node in order:
            if parent[node] >= 0:
                send(parent[node], node)
        beliefs = beliefs_now()
        keep(beliefs)
        return BeliefPropagationResult(
            beliefs, 1, True, 0.0, messages, {i: np.array(h) for i, h in history.items()}, mode
        )
    if schedule != "sequential":
        raise ValueError(f"unknown schedule {schedule!r}")
    return _batched(network, mode, max_iterations, tolerance, damping, record, schedule)


def _sweep_batches(network: PairwiseMarkovNetwork, directed: Sequence[tuple[int, int]]) -> list[np.ndarray]:
    """The sequential schedule's sweep as batches of mutually independent directed edges.

    The sweep goes from the leaves toward the roots in reverse breadth-first order, then back (on
    a forest: the exact two-pass schedule). An edge's message reads the messages into its source
    from every neighbour but its destination; it must come after those the sweep updates before
    it, and no later than those the sweep updates after it (which it must still see unchanged).
    Levels assigned greedily in sweep order meet both, so updating level by level, each level at
    once, gives exactly the in-place sweep's messages in far fewer, larger array operations.
    """
    order, _ = _tree_parents(network)
    rank = {node: r for r, node in enumerate(order)}
    index = {key: e for e, key in enumerate(directed)}
    forward = sorted(directed, key=lambda key: (-rank[key[0]], -rank[key[1]]))
    forward += sorted(directed, key=lambda key: (rank[key[0]], rank[key[1]]))
    batches: list[list[int]] = []
    for half in (forward[: len(directed)], forward[len(directed):]):
        level: dict[tuple[int, int], int] = {}
        for src, dst in half:
            # Messages into src (read by this edge) and those this edge feeds (out of dst).
            feeds_me = [level[(k, src)] + 1 for k in network.neighbours[src] if (k, src) in level and k != dst]
            i_feed = [level[(dst, k)] for k in network.neighbours[dst] if (dst, k) in level and k != src]
            level[(src, dst)] = max([0, *feeds_me, *i_feed])
        depth = max(level.values(), default=-1) + 1
        grouped: list[list[int]] = [[] for _ in range(depth)]
        for key, value in level.items():
            grouped[value].append(index[key])
        batches.extend(grouped)
    return [np.array(sorted(batch), dtype=np.int64) for batch in batches if batch]


def _batched(
    network: PairwiseMarkovNetwork,
    mode: Mode,
    max_iterations: int,
    tolerance: float,
    damping: float,
    record: Sequence[int],
    schedule: Schedule,
) -> BeliefPropagationResult:
    """Loopy BP whose messages are updated in batches, each one batched array step.

    ``flooding`` is one batch of every directed edge per iteration; ``sequential`` is the sweep's
    levels (:func:`_sweep_batches`), each level reading the messages the levels before it wrote.

    States are padded to the largest ``K``: a padded state has evidence ``-inf`` (so it sends
    nothing) and its table rows and columns are 0, so it receives nothing either; messages hold
    ``log 1`` there, which keeps ``-inf − -inf`` out of the arithmetic. Each iteration is then a
    handful of array operations over all ``2E`` directed edges, whatever their number, instead
    of ``2E`` small ones (Eq. 13 for a whole batch of ``(i, j)`` at once; Eq. 14 at the end).
    """
    sizes = np.array(network.sizes)
    n, width = network.n_nodes, int(sizes.max())
    real = np.arange(width)[None, :] < sizes[:, None]  # n × K: which padded slots are states
    unary = np.full((n, width), -np.inf)
    for i, u in enumerate(network.log_unary):
        unary[i, : len(u)] = u
    pairs = [(i, j, table) for (i, j), table in zip(network.edges, network.log_pairwise, strict=True)]
    directed = pairs + [(j, i, t.T) for i, j, t in pairs]
    count = len(directed)
    src = np.array([d[0] for d in directed], dtype=np.int64)
    dst = np.array([d[1] for d in directed], dtype=np.int64)
    reverse = np.concatenate([np.arange(len(pairs)) + len(pairs), np.arange(len(pairs))])
    tables = np.full((count, width, width), 0.0 if mode == "sum" else -np.inf)
    row_max = np.zeros((count, width))
    for e, (_, _, table) in enumerate(directed):
        if mode == "sum":
            # Scaled per row as in _DirectedEdge: no row underflows, no exp per iteration.
            top = np.max(table, axis=1)
            top = np.where(np.isfinite(top), top, 0.0)
            row_max[e, : len(top)] = top
            tables[e, : table.shape[0], : table.shape[1]] = np.exp(table - top[:, None])
        else:
            tables[e, : table.shape[0], : table.shape[1]] = table
    # Incoming messages summed per node with one reduceat over the edges sorted by destination.
    by_dst = np.argsort(dst, kind="stable")
    receivers, starts = np.unique(dst[by_dst], return_index=True)
    dst_real = real[dst]
    messages = np.zeros((count, width))
    floor = np.log(_TINY)

    def totals_of(current: np.ndarray) -> np.ndarray:
        totals = unary.copy()
        if count:
            totals[receivers] += np.add.reduceat(current[by_dst], starts, axis=0)
        return totals

    def beliefs_of(current: np.ndarray) -> list[np.ndarray]:
        totals = totals_of(current)
        return [_normalise(totals[i, : sizes[i]]) for i in range(n)]

    history: dict[int, list[np.ndarray]] = {i: [] for i in record}

    def keep(current: np.ndarray) -> None:
        beliefs = beliefs_of(current)
        for i in record:
            history[i].append(np.exp(beliefs[i]))

    if record:
        keep(messages)
    keep_old, keep_new = np.log(damping) if damping else -np.inf, np.log1p(-damping)
    iterations, residual, converged = 0, np.inf, False
    batches = (
        [np.arange(count)] if schedule == "flooding"
        else _sweep_batches(network, list(zip(src.tolist(), dst.tolist(), strict=True)))
    )
    while count and iterations < max_iterations and not converged:
        start = messages.copy()
        for batch in batches:
            inputs = totals_of(messages)[src[batch]] - messages[reverse[batch]]
            if mode == "sum":
                shifted = inputs + row_max[batch]
                top = shifted.max(axis=1, keepdims=True)
                if not np.all(np.isfinite(top)):
                    raise ValueError("a node has no state with non-zero probability")
                summed = np.matmul(np.exp(shifted - top)[:, None, :], tables[batch])[:, 0, :]
                new = np.log(np.maximum(summed, _TINY)) + top
            else:
                new = np.maximum((tables[batch] + inputs[:, :, None]).max(axis=1), floor)
            live = dst_real[batch]
            new = np.where(live, new, -np.inf)
            new -= new.max(axis=1, keepdims=True)
            if damping:
                new = np.logaddexp(keep_new + new, keep_old + np.where(live, messages[batch], -np.inf))
            messages[batch] = np.where(live, new, 0.0)
        p = np.where(dst_real, np.exp(messages), 0.0)
        q = np.where(dst_real, np.exp(start), 0.0)
        residual = float(np.max(np.abs(p / p.sum(1, keepdims=True) - q / q.sum(1, keepdims=True))))
        iterations += 1
        converged = residual < tolerance
        if record:
            keep(messages)
    if not count:
        iterations, residual, converged = 0, 0.0, True
    log_messages = {
        (int(s), int(d)): messages[e, : sizes[d]].copy() for e, (s, d) in enumerate(zip(src, dst, strict=True))
    }
    return BeliefPropagationResult(
        beliefs_of(messages), iterations, converged, residual, log_messages,
        {i: np.array(h) for i, h in history.items()}, mode,
    )


def map_configuration(network: PairwiseMarkovNetwork, result: BeliefPropagationResult) -> np.ndarray:
    """The most probable state of every node from a max-product result.

    On a forest the states are decoded by back-tracking from each root through the converged
    max-product messages, which gives the exact joint maximiser even when max-marginals tie; on a
    graph with loops each node takes the argmax of its max-marginal.
    """
    if result.mode != "max":
        raise ValueError("map_configuration needs a max-product result (mode='max')")
    if not network.is_forest():
        return np.array([int(np.argmax(b)) for b in result.log_beliefs])
    order, parent = _tree_parents(network)
    states = np.zeros(network.n_nodes, dtype=np.int64)
    for node in order:
        if parent[node] < 0:
            states[node] = int(np.argmax(result.log_beliefs[node]))
            continue
        up = parent[node]
        edge_index = network.edges.index((up, node)) if (up, node) in network.edges else None
        if edge_index is not None:
            from_parent = network.log_pairwise[edge_index][states[up], :]
        else:
            from_parent = network.log_pairwise[network.edges.index((node, up))][:, states[up]]
        others = sum(
            (result.log_messages[(k, node)] for k in network.neighbours[node] if k != up), 0.0
        )
        states[node] = int(np.argmax(network.log_unary[node] + others + from_parent))
    return states
