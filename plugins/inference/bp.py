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
    (probabilities) before the first iteration and after each one, ``(iterations + 1) × K_i``;
    ``log_messages[(i, j)]`` the last message ``i → j``, up to a constant factor (Eq. 13's α).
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


def _send(log_table: np.ndarray, log_input: np.ndarray, mode: Mode) -> np.ndarray:
    """``log m_src→dst`` through ``log_table`` (rows: source states) from the source's evidence
    times its other incoming messages; sent once, so a direct log-sum-exp costs less than
    preparing a scaled table."""
    joint = log_table + log_input[:, None]
    if mode == "max":
        return _rescale(joint.max(axis=0))
    top = joint.max(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        message = np.log(np.exp(joint - top).sum(axis=0)) + top
    # A state no source state can reach (all -inf: NaN above) gets probability 0.
    message[np.isneginf(top)] = -np.inf
    return _rescale(message)


def _pair_marginals(
    network: PairwiseMarkovNetwork, record: Sequence[int]
) -> BeliefPropagationResult | None:
    """Exact sum-product on a forest of single edges and lone nodes (the single-frame arm model:
    two elbow–wrist pairs), fused into a few array operations per edge.

    For an edge ``(i, j)`` the two-pass schedule's beliefs are the margins of the edge's joint
    ``P(s_i, s_j) ∝ exp(u_i + A_ij + u_j)``, taken with one max shift: row sums give ``b_i``,
    column sums ``b_j`` (Eq. 14), and the messages follow as ``log m_i→j = log b_j − u_j``
    (Eq. 13 up to α, left unscaled). The shift keeps the largest entry at 1, so the normaliser
    is at least 1; entries more than ~745 nats below it underflow to probability 0, which
    changes no probability by more than ``1e-300``. Where a node's own evidence forbids a state
    (``u_j = -inf``), the message there is reported as ``-inf``: no belief reads it. Returns
    ``None`` when the joint has no finite entry, for the general path to report.
    """
    unary = network.log_unary
    beliefs: list[np.ndarray] = [np.empty(0)] * network.n_nodes
    messages: dict[tuple[int, int], np.ndarray] = {}
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for (i, j), table in zip(network.edges, network.log_pairwise, strict=True):
            joint = table + unary[i][:, None]
            joint += unary[j]
            top = joint.max()
            if not np.isfinite(top):
                return None
            joint = np.exp(joint - top, out=joint)
            row, column = joint.sum(axis=1), joint.sum(axis=0)
            log_total = np.log(row.sum())
            beliefs[i], beliefs[j] = np.log(row) - log_total, np.log(column) - log_total
            for a, b in ((i, j), (j, i)):
                message = np.full(len(unary[b]), -np.inf)
                messages[(a, b)] = np.subtract(beliefs[b], unary[b], out=message,
                                               where=unary[b] > -np.inf)
        for component in network.components:
            if len(component) == 1:
                beliefs[component[0]] = _normalise(unary[component[0]])
    history = {i: np.exp(np.stack([_normalise(unary[i]), beliefs[i]])) for i in record}
    return BeliefPropagationResult(beliefs, 1, True, 0.0, messages, history, "sum")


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
        ``iterations == 1``; it refuses a graph with loops. For ``sum`` on a forest of single
        edges and lone nodes (the single-frame arm model) it is fused into a few array operations
        per edge (:func:`_pair_marginals`).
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
        return _batched([network], mode, max_iterations, tolerance, damping, record, schedule)[0]
    if schedule != "tree":
        raise ValueError(f"unknown schedule {schedule!r}")
    if mode == "sum" and all(len(c) <= 2 for c in network.components):
        fused = _pair_marginals(network, record)
        if fused is not None:
            return fused
    if not network.is_forest():
        raise ValueError("the tree schedule needs a graph without loops; use 'flooding'")
    tables = {}
    for (i, j), table in zip(network.edges, network.log_pairwise, strict=True):
        tables[(i, j)], tables[(j, i)] = table, table.T
    messages = {key: np.zeros(network.sizes[key[1]]) for key in tables}
    unary = network.log_unary

    def beliefs_now() -> list[np.ndarray]:
        return [
            _normalise(unary[i] + sum((messages[(k, i)] for k in network.neighbours[i]), 0.0))
            for i in range(network.n_nodes)
        ]

    def send(src: int, dst: int) -> None:
        incoming = unary[src] + sum(
            (messages[(k, src)] for k in network.neighbours[src] if k != dst), 0.0
        )
        messages[(src, dst)] = _send(tables[(src, dst)], incoming, mode)

    history = {i: [np.exp(_normalise(unary[i]))] for i in record}
    order, parent = _tree_parents(network)
    for node in reversed(order):
        if parent[node] >= 0:
            send(node, parent[node])
    for node in order:
        if parent[node] >= 0:
            send(parent[node], node)
    beliefs = beliefs_now()
    for i in record:
        history[i].append(np.exp(beliefs[i]))
    return BeliefPropagationResult(
        beliefs, 1, True, 0.0, messages, {i: np.array(h) for i, h in history.items()}, mode
    )


def belief_propagation_many(
    networks: Sequence[PairwiseMarkovNetwork],
    *,
    mode: Mode = "sum",
    schedule: Literal["flooding", "sequential"] = "sequential",
    max_iterations: int = 50,
    tolerance: float = 1e-6,
    damping: float = 0.0,
    record: Sequence[int] = (),
) -> list[BeliefPropagationResult]:
    """Loopy BP (:func:`belief_propagation`'s ``flooding`` or ``sequential`` schedule) on several
    networks of the same graph and state-set sizes — one window under each view's priors — in one
    set of array operations, so the per-operation cost is paid once for all of them.

    They iterate together until every one has converged (a network that converged earlier only
    settles further), so each result reports the shared iteration count; its beliefs agree with
    a separate run to within the tolerance.
    """
    if not networks:
        return []
    if not 0.0 <= damping < 1.0:
        raise ValueError(f"damping must be in [0, 1), got {damping}")
    if schedule not in ("flooding", "sequential"):
        raise ValueError(f"unknown schedule {schedule!r}")
    return _batched(networks, mode, max_iterations, tolerance, damping, record, schedule)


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


@dataclass(frozen=True)
class _Plan:
    """The message layout of a graph and schedule, independent of its state sets and tables.

    Directed edge ``e < E`` is ``edges[e]``, ``e ≥ E`` its reverse. Message row ``2E`` is a pad
    (log 1 everywhere) so that index arrays can be rectangular: ``into[i]`` lists the messages into
    node ``i``, and per batch ``others[b][k]`` those into the source of the batch's ``k``-th edge
    except the one from its destination (Eq. 13's ``Π_{k∈N(i)\\j}``).
    """

    src: np.ndarray
    dst: np.ndarray
    batches: tuple[np.ndarray, ...]
    others: tuple[np.ndarray, ...]
    into: np.ndarray


def _make_plan(network: PairwiseMarkovNetwork, schedule: Schedule) -> _Plan:
    directed = [*network.edges, *((j, i) for i, j in network.edges)]
    count = len(directed)
    src = np.array([s for s, _ in directed], dtype=np.int64)
    dst = np.array([d for _, d in directed], dtype=np.int64)
    reverse = (np.arange(count) + count // 2) % max(count, 1)
    into_lists: list[list[int]] = [[] for _ in range(network.n_nodes)]
    for e, d in enumerate(dst.tolist()):
        into_lists[d].append(e)
    degree = max((len(x) for x in into_lists), default=0)

    def padded(rows: list[list[int]], width: int) -> np.ndarray:
        table = np.full((len(rows), max(width, 1)), count, dtype=np.int64)
        for r, row in enumerate(rows):
            table[r, : len(row)] = row
        return table

    others = padded([[k for k in into_lists[s] if k != reverse[e]] for e, s in enumerate(src.tolist())],
                    degree - 1)
    batches = [np.arange(count)] if schedule == "flooding" else _sweep_batches(network, directed)
    return _Plan(src, dst, tuple(batches), tuple(others[b] for b in batches),
                 padded(into_lists, degree))


_PLANS: dict[tuple[int, tuple[tuple[int, int], ...], str], _Plan] = {}
_PLAN_CACHE_SIZE = 64


def _plan_of(network: PairwiseMarkovNetwork, schedule: Schedule) -> _Plan:
    """The plan of a graph shape, built once: a stream's windows all share one or a few shapes,
    and building the sweep levels costs more than a whole BP run."""
    key = (network.n_nodes, network.edges, schedule)
    plan = _PLANS.get(key)
    if plan is None:
        if len(_PLANS) >= _PLAN_CACHE_SIZE:
            del _PLANS[next(iter(_PLANS))]
        plan = _PLANS[key] = _make_plan(network, schedule)
    return plan


def _normalise_rows(log_values: np.ndarray) -> np.ndarray:
    """Each row (last axis) normalised to sum 1 as probabilities (log-sum-exp with a max shift)."""
    top = log_values.max(axis=-1, keepdims=True)
    if not np.all(top > -np.inf):  # also catches NaN
        raise ValueError("a message or belief has no state with non-zero probability")
    return log_values - (top + np.log(np.exp(log_values - top).sum(axis=-1, keepdims=True)))


def _stacked_tables(
    networks: Sequence[PairwiseMarkovNetwork], width: int, mode: Mode
) -> tuple[np.ndarray, np.ndarray]:
    """Every directed edge's table of every network, ``V × 2E × width × width`` (rows: source
    states; edge ``e`` then the reverses), and the row maxima.

    For ``sum`` the tables are ``exp(A − r)`` with ``r`` the row maxima: no row underflows and no
    exp is taken per iteration (``Σ_i exp(v_i + A_ij) = Σ_i exp(v_i + r_i) exp(A_ij − r_i)``);
    padded entries are 0, so a padded state neither sends nor receives. For ``max`` they are the
    log tables with ``-inf`` padding. One stack for all edges makes the preparation a handful of
    array operations whatever the number of edges.
    """
    edges = len(networks[0].edges)
    stack = np.full((len(networks), 2 * edges, width, width), -np.inf)
    for v, network in enumerate(networks):
        for e, table in enumerate(network.log_pairwise):
            stack[v, e, : table.shape[0], : table.shape[1]] = table
    stack[:, edges:] = stack[:, :edges].transpose(0, 1, 3, 2)
    if mode == "max":
        return stack, np.zeros(stack.shape[:3])
    row_max = stack.max(axis=3)
    row_max[~np.isfinite(row_max)] = 0.0
    stack -= row_max[..., None]
    return np.exp(stack, out=stack), row_max


_STACK_LIMIT = 128
"""Above this many states per node, tables are not stacked per batch (copying and exponentiating
the padded stack, twice for the sequential sweep, costs more than the per-edge calls it saves)."""


def _edge_tables(
    networks: Sequence[PairwiseMarkovNetwork], width: int
) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """Per directed edge (edge ``e``, then the reverses) and network, the sum-product table as a
    scaled ``exp``, at its own size, and the log scale of each of its rows (``V × 2E × width``).

    One ``exp(A − max A)`` serves both directions (the reverse is its transpose, a view) when no
    finite entry lies more than 700 nats below the maximum, so nothing underflows; otherwise each
    direction is scaled per row as in :func:`_stacked_tables`.
    """
    edges = len(networks[0].edges)
    tables: list[list[np.ndarray]] = [[] for _ in range(2 * edges)]
    row_max = np.zeros((len(networks), 2 * edges, width))
    for v, network in enumerate(networks):
        for e, table in enumerate(network.log_pairwise):
            rows, columns = table.shape
            top = float(table.max())
            finite = np.isfinite(table)
            if np.isfinite(top) and top - np.min(table, where=finite, initial=top) < 700.0:
                scaled = np.exp(table - top)
                tables[e].append(scaled)
                tables[e + edges].append(scaled.T)
                row_max[v, e, :rows] = top
                row_max[v, e + edges, :columns] = top
                continue
            for directed, oriented in ((e, table), (e + edges, table.T)):
                shift = oriented.max(axis=1)
                shift[~np.isfinite(shift)] = 0.0
                tables[directed].append(np.exp(oriented - shift[:, None]))
                row_max[v, directed, : len(shift)] = shift
    return tables, row_max


def _batched(
    networks: Sequence[PairwiseMarkovNetwork],
    mode: Mode,
    max_iterations: int,
    tolerance: float,
    damping: float,
    record: Sequence[int],
    schedule: Schedule,
) -> list[BeliefPropagationResult]:
    """Loopy BP on networks of one graph and state-set sizes at once, messages updated in
    batches, each one array step for all networks.

    ``flooding`` is one batch of every directed edge per iteration; ``sequential`` is the sweep's
    levels (:func:`_sweep_batches`), each level reading the messages the levels before it wrote.
    The graph's layout (:class:`_Plan`) is cached per shape, and everything per batch that does
    not change between iterations (the source's evidence, the stacked tables) is gathered once.
    Networks iterate together until every one has converged (extra sweeps only settle the
    others further), so they share one iteration count.

    States are padded to the largest ``K``: a padded state has evidence ``-inf`` (so it sends
    nothing) and its table rows and columns are 0, so it receives nothing either. Messages are
    kept up to a constant factor only — BP's ``α`` does not change beliefs — as
    ``log Σ_i exp(v_i − max v) P_ij``, whose largest entry lies in ``[0, log K]`` because the top
    source state's scaled row peaks at 1: bounded without a per-message normalisation. An
    iteration is then about ten array operations per batch (Eq. 13 for a whole batch of
    ``(i, j)`` of every network at once; Eq. 14 at the end). Above :data:`_STACK_LIMIT` states
    (uniform candidates) the matrix-vector products run per edge on unpadded tables
    (:func:`_edge_tables`), the rest of a batch still at once.
    """
    first = networks[0]
    for other in networks[1:]:
        if other.edges != first.edges or other.sizes != first.sizes:
            raise ValueError("networks solved together need the same edges and state-set sizes")
    plan = _plan_of(first, schedule)
    sizes = np.array(first.sizes)
    n, width, count, views = first.n_nodes, int(sizes.max()), len(plan.src), len(networks)
    real = np.arange(width)[None, :] < sizes[:, None]  # n × K: which padded slots are states
    unary = np.full((views, n, width), -np.inf)
    for v, network in enumerate(networks):
        for i, u in enumerate(network.log_unary):
            unary[v, i, : len(u)] = u
    messages = np.zeros((views, count + 1, width))  # the last row is the pad: log 1

    def beliefs_of(nodes: np.ndarray) -> np.ndarray:
        return _normalise_rows(unary[:, nodes] + messages[:, plan.into[nodes]].sum(axis=2))

    recorded = np.array(record, dtype=np.int64)
    history: list[np.ndarray] = []
    if len(recorded):
        history.append(beliefs_of(recorded))
    iterations, residual = 0, np.zeros(views)
    if count:
        order = np.concatenate(plan.batches)
        bounds = np.cumsum([0, *(len(b) for b in plan.batches)]).tolist()
        per_edge = mode == "sum" and width > _STACK_LIMIT
        if per_edge:
            edge_tables, row_max = _edge_tables(networks, width)
            tables = [[edge_tables[e] for e in b.tolist()] for b in plan.batches]
            base = unary[:, plan.src[order]] + row_max[:, order]
        else:
            stacked, row_max = _stacked_tables(networks, width, mode)
            if schedule != "flooding":
                # Laid out in update order (one gather), each batch's tables are a contiguous slice.
                stacked, row_max = stacked[:, order], row_max[:, order]
            tables = [stacked[:, lo:hi] for lo, hi in zip(bounds, bounds[1:], strict=False)]
            base = unary[:, plan.src[order]] + row_max  # the source's evidence, shifted per row
        dst_real = real[plan.dst]
        steps = [(b, list(others.T), base[:, lo:hi], table, dst_real[b])
                 for b, others, lo, hi, table
                 in zip(plan.batches, plan.others, bounds, bounds[1:], tables, strict=False)]
        floor = np.log(_TINY)
        keep_old, keep_new = np.log(damping) if damping else -np.inf, np.log1p(-damping)
        residual = np.full(views, np.inf)

        def probabilities(log_messages: np.ndarray) -> np.ndarray:
            p = np.where(dst_real, np.exp(log_messages), 0.0)
            return p / p.sum(axis=2, keepdims=True)

        while iterations < max_iterations and not np.all(residual < tolerance):
            start = probabilities(messages[:, :count])
            for batch, others, source, table, live in steps:
                # One gather per neighbour column is cheaper than a 3-D gather and a sum.
                inputs = source + messages[:, others[0]]
                for column in others[1:]:
                    inputs += messages[:, column]
                inputs -= inputs.max(axis=2, keepdims=True)  # a node with no state: NaN, caught below
                if per_edge:
                    weights, summed = np.exp(inputs), np.zeros_like(inputs)
                    for k, matrices in enumerate(table):
                        for v, matrix in enumerate(matrices):
                            rows, columns = matrix.shape
                            summed[v, k, :columns] = weights[v, k, :rows] @ matrix
                    new = np.log(np.maximum(summed, _TINY))
                elif mode == "sum":
                    summed = np.matmul(np.exp(inputs)[:, :, None, :], table)[:, :, 0, :]
                    new = np.log(np.maximum(summed, _TINY))
                else:
                    new = np.maximum((table + inputs[..., None]).max(axis=2), floor)
                if damping:
                    # Mixed as probabilities, both normalised over the real states to a peak of 1.
                    old = np.where(live, messages[:, batch], -np.inf)
                    new = np.where(live, new, -np.inf)
                    new = np.logaddexp(keep_new + new - new.max(axis=2, keepdims=True),
                                       keep_old + old - old.max(axis=2, keepdims=True))
                    new[:, ~live] = 0.0
                messages[:, batch] = new
            change = np.abs(probabilities(messages[:, :count]) - start)
            residual = change.reshape(views, -1).max(axis=1)
            if not np.all(np.isfinite(residual)):
                raise ValueError("a node has no state with non-zero probability")
            iterations += 1
            if len(recorded):
                history.append(beliefs_of(recorded))
        peak = np.where(dst_real, messages[:, :count], -np.inf).max(axis=2, keepdims=True)
        messages[:, :count] -= peak
    beliefs = beliefs_of(np.arange(n))
    steps_kept = np.stack(history, axis=1) if history else None  # V × iterations+1 × R × K
    results = []
    for v in range(views):
        log_messages = {
            (s, d): messages[v, e, : first.sizes[d]].copy()
            for e, (s, d) in enumerate(zip(plan.src.tolist(), plan.dst.tolist(), strict=True))
        }
        kept = {} if steps_kept is None else {
            int(i): np.exp(steps_kept[v, :, r, : sizes[i]]) for r, i in enumerate(recorded)
        }
        results.append(BeliefPropagationResult(
            [beliefs[v, i, : sizes[i]] for i in range(n)], iterations,
            bool(residual[v] < tolerance) or not count, float(residual[v]), log_messages, kept, mode,
        ))
    return results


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
