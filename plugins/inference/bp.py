"""Belief propagation on discrete pairwise Markov networks (engine-independent).

A network has nodes with state sets of different sizes ``K_i``, a log evidence vector per node
(``log P(x_i|s_i)``) and a log compatibility matrix per edge (``log P_ij(s_i, s_j)``, ``K_i × K_j``).
Loopy messages live in log space and are normalised after every update; each update is one
vectorised ``K_i × K_j`` reduction, so Python loops run over edges and iterations only, never over
states. The exact two-pass run on a forest works in probability space (matrix-vector products),
all edges at once for a forest of single edges, falling back to log space outside its range.

References
----------
.. [1] J. Gao and J. Shi, "Multiple Frame Motion Inference Using Belief Propagation", FG 2004,
   Eqs. (13)-(14).
.. [2] J. S. Yedidia, W. T. Freeman and Y. Weiss, "Generalized Belief Propagation", NIPS 2001.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np

Mode = Literal["sum", "max"]
Schedule = Literal["flooding", "sequential", "tree"]

_TINY = np.finfo(np.float64).tiny


@dataclass(frozen=True)
class ScaledTable:
    """A pairwise table as sum-product multiplies by it, in both orientations (rows: the source's
    states): ``forward = exp(A − r)`` with ``r = forward_shift`` the row maxima, and ``backward``
    the same of ``Aᵀ``. Every row peaks at 1, so no row underflows whatever the table's range, and
    ``Σ_i exp(v_i + A_ij) = Σ_i exp(v_i + r_i) forward_ij`` needs no exp of the table per message.
    Made once per table (:func:`scaled_table`); a caller whose tables recur in many networks (a
    frame in every window it sits in) passes them to :class:`PairwiseMarkovNetwork`, and loopy
    runs pad them to a window's width once, not once per window (:meth:`padded_tables`).

    Loopy sum-product multiplies in the tables' dtype: ``float32`` tables (``dtype=np.float32``)
    halve the memory the products stream and run about four times faster, at a relative rounding
    of ``6e-8`` per product (far below a stopping tolerance of ``1e-4``); a message entry below
    ``float32``'s least normal (``1e-38`` of the message's peak, i.e. probability 0 for any
    purpose) is floored there instead of at ``1e-308``. The shifts stay ``float64``.

    In ``float32``, entries below the square root of the least normal (:func:`_product_cut`,
    ``e^-43.7`` of the row's peak) are stored as 0, as are weights that small in the products: a
    product of two kept values is then never subnormal, and subnormal arithmetic runs ~100×
    slower. What is dropped is below ``K·e^-43.7 ≈ 1e-16`` of a message's peak — nothing, unless
    the other factors of a belief favour the state by more than ``e^40``, as the arm model's
    evidence and priors never do. ``float64`` tables keep every entry (exact, as before)."""

    forward: np.ndarray
    forward_shift: np.ndarray
    backward: np.ndarray
    backward_shift: np.ndarray
    # Per width, the tables and shifts as a loopy run lays them out (:meth:`padded_tables`).
    _padded: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, init=False, repr=False, compare=False)

    def padded_tables(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        """``forward`` and ``backward``, each in the corner of a ``width × width`` block of 0s (a
        padded state receives nothing), as a loopy run stacks them; made once per width, for a
        frame's tables sit in every window that holds the frame."""
        return self._padded_pair("tables", width, self.forward, self.backward)

    def padded_shifts(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        """``forward_shift`` and ``backward_shift`` padded with 0 to ``width`` (:meth:`padded_tables`)."""
        return self._padded_pair("shifts", width, self.forward_shift, self.backward_shift)

    def _padded_pair(self, kind: str, width: int, forward: np.ndarray,
                     backward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = (kind, width)
        if key not in self._padded:
            self._padded[key] = (_in_corner(forward, width), _in_corner(backward, width))
        return self._padded[key]


def _in_corner(array: np.ndarray, width: int) -> np.ndarray:
    """``array`` in the corner of a block of 0s ``width`` long on each of its axes, read-only (it
    is kept and shared)."""
    block = np.zeros((width,) * array.ndim, array.dtype)
    block[tuple(slice(0, k) for k in array.shape)] = array
    block.flags.writeable = False
    return block


def _product_cut(dtype: np.dtype | type) -> float:
    """For single precision, half the log of its least normal: two factors above it never
    multiply into a subnormal (see :class:`ScaledTable`); ``-inf`` (no cut) for ``float64``."""
    if np.dtype(dtype) == np.float64:
        return -np.inf
    return float(np.log(np.finfo(dtype).tiny)) / 2.0


def _scaled_rows(log_table: np.ndarray, dtype: type) -> tuple[np.ndarray, np.ndarray]:
    shift = log_table.max(axis=1)
    shift[~np.isfinite(shift)] = 0.0  # a row of -inf: a forbidden source state, all zeros
    relative = log_table - shift[:, None]
    scaled = np.exp(relative).astype(dtype, copy=False)
    scaled[relative < _product_cut(dtype)] = 0.0
    return scaled, shift


def scaled_table(log_table: np.ndarray, dtype: type = np.float64) -> ScaledTable:
    """The :class:`ScaledTable` of a log pairwise table (``K_i × K_j``), its tables in ``dtype``."""
    table = np.asarray(log_table, dtype=np.float64)
    return ScaledTable(*_scaled_rows(table, dtype), *_scaled_rows(table.T, dtype))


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
    scaled_pairwise : sequence of ScaledTable, optional
        Per edge :func:`scaled_table` of its ``log_pairwise`` (loopy sum-product uses them, the
        tree schedule's sum-product those in double precision), when the caller keeps them;
        otherwise loopy runs make them on each run.
    """

    log_unary: Sequence[np.ndarray]
    edges: Sequence[tuple[int, int]]
    log_pairwise: Sequence[np.ndarray]
    scaled_pairwise: Sequence[ScaledTable] | None = None
    neighbours: tuple[tuple[int, ...], ...] = field(init=False, repr=False)
    sizes: tuple[int, ...] = field(init=False, repr=False)
    components: tuple[tuple[int, ...], ...] = field(init=False, repr=False)
    pair_layout: _PairLayout | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        unary = tuple(np.asarray(u, dtype=np.float64) for u in self.log_unary)
        pairwise = tuple(np.asarray(p, dtype=np.float64) for p in self.log_pairwise)
        edges = tuple((int(i), int(j)) for i, j in self.edges)
        if len(edges) != len(pairwise):
            raise ValueError(f"{len(edges)} edges but {len(pairwise)} pairwise matrices")
        if self.scaled_pairwise is not None and len(self.scaled_pairwise) != len(pairwise):
            raise ValueError(f"{len(pairwise)} pairwise matrices but {len(self.scaled_pairwise)} scaled")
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
        if self.scaled_pairwise is not None:
            object.__setattr__(self, "scaled_pairwise", tuple(self.scaled_pairwise))
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "neighbours", tuple(tuple(n) for n in neighbours))
        object.__setattr__(self, "sizes", tuple(len(u) for u in unary))
        object.__setattr__(self, "components", _components(self))
        object.__setattr__(self, "pair_layout", _pair_layout(unary, edges, pairwise, neighbours,
                                                           self.scaled_pairwise))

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
    log_messages: Mapping[tuple[int, int], np.ndarray]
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


class _PairMessages(Mapping[tuple[int, int], np.ndarray]):
    """The messages of a forest of single edges, each derived when asked for from the beliefs,
    ``log m_a→b = log b_b − u_b`` (``-inf`` where ``b``'s own evidence forbids the state): exact
    sum-product on such a forest is read through its beliefs, so a run does not pay for messages
    that few callers look at."""

    def __init__(self, unary: Sequence[np.ndarray], beliefs: Sequence[np.ndarray],
                 keys: Sequence[tuple[int, int]]) -> None:
        self._unary, self._beliefs, self._keys = unary, beliefs, keys

    def __getitem__(self, key: tuple[int, int]) -> np.ndarray:
        if key not in self._keys:
            raise KeyError(key)
        unary = self._unary[key[1]]
        message = np.full(len(unary), -np.inf)
        return np.subtract(self._beliefs[key[1]], unary, out=message, where=unary > -np.inf)

    def __iter__(self) -> Iterator[tuple[int, int]]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


class _LogMessages(Mapping[tuple[int, int], np.ndarray]):
    """Messages kept as probabilities (:func:`_tree_marginals`), their log taken when asked for."""

    def __init__(self, probabilities: Mapping[tuple[int, int], np.ndarray]) -> None:
        self._probabilities = probabilities

    def __getitem__(self, key: tuple[int, int]) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log(self._probabilities[key])

    def __iter__(self) -> Iterator[tuple[int, int]]:
        return iter(self._probabilities)

    def __len__(self) -> int:
        return len(self._probabilities)


_STACKED_PAIRS_UP_TO = 4096
"""Table entries up to which a forest of single edges is stacked (:class:`_PairLayout`): on the
detected candidates' ~15 × 80 tables a numpy call costs more than its arithmetic, so one call for
every edge is the saving; a uniform grid's 400 × 400 tables would be copied for nothing."""

_PADDING, _ONES = np.full(_STACKED_PAIRS_UP_TO, -np.inf), np.ones(_STACKED_PAIRS_UP_TO)
_PADDING.flags.writeable = _ONES.flags.writeable = False  # sliced into every layout

_SAFE_TOTALS = (1e-200, 1e200)
"""The normalisers a probability-space run accepts: inside, no entry overflowed and what
underflowed is below ``1e-108`` of the total; outside, the exact log-space path answers."""


class _PairLayout(NamedTuple):
    """A forest of single edges laid out for :func:`_stacked_pair_marginals`: every edge's log
    table in one ``E × R × C`` stack (rows: its first node) and its two nodes' evidence in one
    ``E × (R + C)`` array, padded with ``-inf`` so that a padded state has probability 0; for
    tables given as double-precision probabilities (:class:`ScaledTable`), also their forward
    tables in one stack like the log tables' (padded with 0) and their row shifts laid out like
    the evidence (0 on the column nodes), for :func:`_stacked_pair_products`. Copies of the
    network's own arrays, made at construction, no arithmetic: the junction tree, as pgmpy's
    ``BeliefPropagation`` builds its own before a query."""

    log_tables: np.ndarray
    evidence: np.ndarray
    tables: np.ndarray | None  # E × R × C forward tables, or None: log tables only
    shifts: np.ndarray | None  # E × (R + C): the tables' row shifts on the row nodes
    row_evidence: np.ndarray  # E × R × 1 view of ``evidence``
    column_evidence: np.ndarray  # E × 1 × C view
    row_ones: np.ndarray  # R
    column_ones: np.ndarray  # C
    total_ones: np.ndarray  # R × 1: an edge's total as an E × 1 column
    slots: tuple[tuple[int, int, int], ...]  # per node: (edge, first, end) in evidence; lone: empty
    lone: tuple[int, ...]
    message_keys: tuple[tuple[int, int], ...]


def _pair_layout(
    unary: Sequence[np.ndarray], edges: Sequence[tuple[int, int]], pairwise: Sequence[np.ndarray],
    neighbours: Sequence[Sequence[int]], scaled: Sequence[ScaledTable] | None,
) -> _PairLayout | None:
    """The :class:`_PairLayout` of a network whose components are single edges and lone nodes
    (no node has two neighbours), with tables of at most :data:`_STACKED_PAIRS_UP_TO` entries;
    ``None`` for any other."""
    if not edges or max(map(len, neighbours)) > 1:
        return None
    shapes = [t.shape for t in pairwise]
    rows, columns = max(r for r, _ in shapes), max(c for _, c in shapes)
    if rows * columns > _STACKED_PAIRS_UP_TO:
        return None
    log_tables = _stacked(pairwise, rows, columns, -np.inf)
    tables = shifts = None
    if scaled is not None and all(s.forward.dtype == np.float64 for s in scaled):
        tables = _stacked([s.forward for s in scaled], rows, columns, 0.0)
        shifts = np.zeros((len(edges), rows + columns))
        for e, s in enumerate(scaled):
            shifts[e, : len(s.forward_shift)] = s.forward_shift
    pieces: list[np.ndarray] = []
    slots = [(0, 0, 0)] * len(unary)
    keys: list[tuple[int, int]] = []
    for e, ((i, j), (k_i, k_j)) in enumerate(zip(edges, shapes, strict=True)):
        pieces += (unary[i], _PADDING[: rows - k_i], unary[j], _PADDING[: columns - k_j])
        slots[i], slots[j] = (e, 0, k_i), (e, rows, rows + k_j)
        keys += ((i, j), (j, i))
    evidence = np.concatenate(pieces).reshape(len(edges), rows + columns)
    lone = tuple(i for i, n in enumerate(neighbours) if not n)
    return _PairLayout(
        log_tables, evidence, tables, shifts, evidence[:, :rows, None], evidence[:, None, rows:],
        _ONES[:rows], _ONES[:columns], _ONES[:rows, None], tuple(slots), lone, tuple(keys),
    )


def _stacked(tables: Sequence[np.ndarray], rows: int, columns: int, padding: float) -> np.ndarray:
    """The tables in one ``len(tables) × rows × columns`` stack, each in its corner of ``padding``."""
    if all(t.shape == (rows, columns) for t in tables):
        return np.stack(tables)
    stack = np.full((len(tables), rows, columns), padding)
    for e, table in enumerate(tables):
        stack[e, : table.shape[0], : table.shape[1]] = table
    return stack


_LARGEST_WEIGHT = float(np.log(1e20))
"""The largest log weight (evidence plus row shift) :func:`_stacked_pair_products` takes: with
every weight at most ``1e20`` and the tables at most 1, a product that underflows (below
``2.2e-308``, in any of its factors) loses at most ``4096 · 2.2e-308 · 1e40 ≈ 1e-264`` of mass,
nothing beside a total of at least ``1e-200`` (:data:`_SAFE_TOTALS`), and none can overflow."""


def _stacked_pair_products(
    layout: _PairLayout, tables: np.ndarray, shifts: np.ndarray, record: Sequence[int]
) -> tuple[list[np.ndarray], dict[int, np.ndarray]] | None:
    """:func:`_stacked_pair_marginals` from the tables given as probabilities (``tables``:
    ``F = exp(A − r)``, ``shifts``: ``r``, :class:`_PairLayout`), so that no table is
    exponentiated: an edge's joint is ``w_i F_ij q_j`` with weights ``w = exp(u_i + r)`` and
    ``q = exp(u_j)``, its margins ``w ⊙ (F q)`` and ``q ⊙ (wᵀ F)`` — one sum and one exp of the
    evidence, two matrix-vector products and a multiply for the whole stack (Eq. 14). A weight
    above :data:`_LARGEST_WEIGHT` or a total outside :data:`_SAFE_TOTALS` returns ``None``, for
    the log tables' path.
    """
    rows = len(layout.row_ones)
    weights = layout.evidence + shifts
    if not np.maximum.reduce(weights, axis=None) <= _LARGEST_WEIGHT:  # also catches NaN
        return None
    np.exp(weights, out=weights)
    margins = np.empty(weights.shape)
    np.matmul(tables, weights[:, rows:, None], out=margins[:, :rows, None])
    np.matmul(weights[:, None, :rows], tables, out=margins[:, None, rows:])
    margins *= weights
    totals = margins[:, :rows] @ layout.total_ones
    low, high = _SAFE_TOTALS
    if not all(low < total < high for (total,) in totals.tolist()):
        return None
    margins /= totals
    with np.errstate(divide="ignore"):
        log_margins = np.log(margins)
    beliefs = [log_margins[e, first:end] for e, first, end in layout.slots]
    return beliefs, _stacked_history(layout, margins, record) if record else {}


def _stacked_pair_marginals(
    layout: _PairLayout, record: Sequence[int]
) -> tuple[list[np.ndarray], dict[int, np.ndarray]] | None:
    """Exact sum-product on a forest of single edges (the single-frame arm model without its
    wrists' edge: two elbow–wrist pairs), every edge at once.

    An edge's two-pass beliefs are the margins of its joint ``P(s_i, s_j) ∝ exp(u_i + A_ij + u_j)``
    (Eq. 14; the messages follow as ``log m_i→j = log b_j − u_j``, :class:`_PairMessages`): one
    sum, one exp and two matrix-vector products (row and column sums) for the whole stack, the
    padded states adding 0. Without a max shift: a joint whose normaliser leaves
    :data:`_SAFE_TOTALS` (an entry beyond ``e^±460``) returns ``None``, for the exact path.
    Returns the log beliefs (lone nodes: empty) and the recorded nodes' history
    (:func:`_stacked_history`).
    """
    rows = len(layout.row_ones)
    joint = layout.log_tables + layout.row_evidence
    joint += layout.column_evidence
    margins = np.empty(layout.evidence.shape)
    with np.errstate(over="ignore", divide="ignore"):
        np.exp(joint, out=joint)
        np.matmul(joint, layout.column_ones, out=margins[:, :rows])
        np.matmul(layout.row_ones, joint, out=margins[:, rows:])
        totals = margins[:, :rows] @ layout.total_ones
        low, high = _SAFE_TOTALS
        if not all(low < total < high for (total,) in totals.tolist()):
            return None
        margins /= totals
        log_margins = np.log(margins)
    beliefs = [log_margins[e, first:end] for e, first, end in layout.slots]
    return beliefs, _stacked_history(layout, margins, record) if record else {}


def _stacked_history(
    layout: _PairLayout, margins: np.ndarray, record: Sequence[int]
) -> dict[int, np.ndarray]:
    """The recorded nodes' beliefs before the pass (their normalised evidence) and after
    (``margins``, normalised), ``2 × K`` each, for all edges' nodes in one stack."""
    rows = len(layout.row_ones)
    sizes = [rows, layout.evidence.shape[1] - rows]
    starts = [0, rows]
    top = np.maximum.reduceat(layout.evidence, starts, axis=1)  # finite: the joint had mass
    prior = np.exp(layout.evidence - np.repeat(top, sizes, axis=1))
    prior /= np.repeat(np.add.reduceat(prior, starts, axis=1), sizes, axis=1)
    both = np.stack([prior, margins], axis=1)
    return {node: both[e, :, first:end] for node, (e, first, end) in enumerate(layout.slots)
            if node in record}


def _tree_marginals(network: PairwiseMarkovNetwork, record: Sequence[int]) -> tuple[
    list[np.ndarray], dict[tuple[int, int], np.ndarray], dict[int, np.ndarray]
] | None:
    """Exact sum-product on a forest by the two-pass schedule in probability space: Eq. (13) as
    ``m_i→j = P_ijᵀ (p_i ⊙ Π_{k≠j} m_k→i)`` with ``p_i = exp(u_i − max u_i)`` and
    ``P_ij = exp(A_ij − max A_ij)`` — a matrix-vector product and a multiply per message, where the
    log-space path takes a log-sum-exp of the whole table. Both factors peak at 1, so a message is
    at most ``K`` and unnormalised messages cannot overflow on a small tree; every node's belief
    total is the same normaliser ``Z`` (up to rounding), and a ``Z`` outside :data:`_SAFE_TOTALS`
    returns ``None``, for the log-space path. A table given as probabilities
    (:class:`ScaledTable`, rows shifted by ``r``; double precision) is used as
    ``exp(A − max r) = d ⊙ F`` with ``d = exp(r − max r)`` applied to the vector, so the table is
    never exponentiated. Returns the log beliefs, the messages (probabilities, up to a constant
    factor) and the recorded nodes' beliefs before and after the pass (``2 × K``).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _probability_passes(network, record)


def _probability_passes(network: PairwiseMarkovNetwork, record: Sequence[int]) -> tuple[
    list[np.ndarray], dict[tuple[int, int], np.ndarray], dict[int, np.ndarray]
] | None:
    order, parent = _tree_parents(network)
    unary = network.log_unary
    scaled = network.scaled_pairwise
    p = [np.exp(u - np.maximum.reduce(u)) for u in unary]
    # Per directed edge (src, dst): the table, d (or None), and whether src is its row node.
    oriented: dict[tuple[int, int], tuple[np.ndarray, np.ndarray | None, bool]] = {}
    for e, ((i, j), table) in enumerate(zip(network.edges, network.log_pairwise, strict=True)):
        if scaled is not None and scaled[e].forward.dtype == np.float64:
            shift = scaled[e].forward_shift
            probabilities, row_factors = scaled[e].forward, np.exp(shift - np.maximum.reduce(shift))
        else:
            probabilities, row_factors = np.subtract(table, np.maximum.reduce(table, axis=None)), None
            np.exp(probabilities, out=probabilities)  # in place: a uniform grid's table is 1.3 MB
        oriented[(i, j)] = (probabilities, row_factors, True)
        oriented[(j, i)] = (probabilities, row_factors, False)

    def send(src: int, dst: int, weights: np.ndarray) -> np.ndarray:
        table, row_factors, forward = oriented[(src, dst)]
        if forward:
            return (weights if row_factors is None else weights * row_factors) @ table
        message = table @ weights
        return message if row_factors is None else message * row_factors

    messages: dict[tuple[int, int], np.ndarray] = {}

    def gathered(node: int, skip: int) -> np.ndarray:
        weights = p[node]
        for other in network.neighbours[node]:
            if other != skip:
                weights = weights * messages[(other, node)]
        return weights

    for node in reversed(order):  # leaves to roots
        if parent[node] >= 0:
            messages[(node, parent[node])] = send(node, parent[node], gathered(node, parent[node]))
    for node in order:  # and back
        if parent[node] >= 0:
            messages[(parent[node], node)] = send(parent[node], node, gathered(parent[node], node))
    beliefs = [gathered(node, -1) for node in range(network.n_nodes)]
    totals = [float(np.add.reduce(b)) for b in beliefs]
    low, high = _SAFE_TOTALS
    if not all(low < total < high for total in totals):
        return None
    beliefs = [b / total for b, total in zip(beliefs, totals, strict=True)]
    history = {i: np.stack([p[i] / np.add.reduce(p[i]), beliefs[i]]) for i in record}
    return [np.log(b) for b in beliefs], messages, history


def _exact_sum_product(
    network: PairwiseMarkovNetwork, record: Sequence[int]
) -> BeliefPropagationResult | None:
    """The tree schedule's sum-product by the fast paths: stacked pairs (from the tables given as
    probabilities, else from the log tables), else probability space; ``None`` when none's range
    holds."""
    unary = network.log_unary
    messages: Mapping[tuple[int, int], np.ndarray]
    layout = network.pair_layout
    stacked = None
    if layout is not None and layout.tables is not None and layout.shifts is not None:
        stacked = _stacked_pair_products(layout, layout.tables, layout.shifts, record)
    if layout is not None and stacked is None:
        stacked = _stacked_pair_marginals(layout, record)
    if stacked is not None and layout is not None:
        beliefs, history = stacked
        for node in layout.lone:
            beliefs[node] = _normalise(unary[node])
            if node in record:
                history[node] = np.exp(np.stack([beliefs[node], beliefs[node]]))
        messages = _PairMessages(unary, beliefs, layout.message_keys)
    else:
        solved = _tree_marginals(network, record)
        if solved is None:
            return None
        beliefs, probabilities, history = solved
        messages = _LogMessages(probabilities)
    return BeliefPropagationResult(beliefs, 1, True, 0.0, messages, history, "sum")


def _components(network: PairwiseMarkovNetwork) -> tuple[tuple[int, ...], ...]:
    """Connected components, each in breadth-first order from its lowest-numbered node."""
    seen = [False] * network.n_nodes
    components = []
    for root in range(network.n_nodes):
        if seen[root]:
            continue
        seen[root] = True
        order = [root]
        for node in order:  # grows while it is read: a breadth-first queue
            for other in network.neighbours[node]:
                if not seen[other]:
                    seen[other] = True
                    order.append(other)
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
        ``iterations == 1``; it refuses a graph with loops. For ``sum`` it runs in probability
        space (:func:`_tree_marginals`), and on a forest of single edges and lone nodes (the
        single-frame arm model without its wrists' edge) in a dozen array operations for all
        edges at once (:func:`_stacked_pair_products` from tables given as probabilities,
        :func:`_stacked_pair_marginals` from log tables).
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
    if not network.is_forest():
        raise ValueError("the tree schedule needs a graph without loops; use 'flooding'")
    if mode == "sum":
        fast = _exact_sum_product(network, record)
        if fast is not None:
            return fast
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

    Each network leaves the batch when it converges, so each result reports its own iteration
    count and agrees with a separate run to rounding.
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

    Directed edge ``e < E`` is ``edges[e]``, ``e ≥ E`` its reverse. The schedule updates them in
    ``order``, batch by batch (``sequential``: every edge twice an iteration), and update ``p``
    writes message row ``p``: a batch writes one contiguous block of rows, in place. A read of
    edge ``e`` takes the row of its latest update by then — fixed by the schedule, so found here
    once. Row ``L = len(order)`` is a pad (log 1 everywhere) so that index arrays can be
    rectangular; row ``L + 1 + p`` holds update ``p``'s source evidence, so that ``reads[b][:, k]``
    — that row, then the messages into the source of the batch's ``k``-th update except the one
    from its destination (Eq. 13's ``Π_{k∈N(i)\\j}``) — is all an update sums, in one gather.
    Each half of the sweep updates every edge once, so the last ``2E`` rows before the pad
    (``final_edges``) hold every message as an iteration leaves it; ``into[i]`` lists those into
    node ``i`` and ``keys`` maps a directed edge ``(src, dst)`` to its row among them.
    """

    src: np.ndarray
    dst: np.ndarray
    batches: tuple[np.ndarray, ...]
    bounds: tuple[int, ...]  # batch b writes rows bounds[b]:bounds[b + 1]
    order: np.ndarray
    reads: tuple[np.ndarray, ...]
    previous: tuple[np.ndarray, ...]  # per batch, its edges' rows before it updates them
    into: np.ndarray
    final_edges: np.ndarray
    keys: Mapping[tuple[int, int], int]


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
    batches = [np.arange(count)] if schedule == "flooding" else _sweep_batches(network, directed)
    order = np.concatenate(batches) if batches else np.zeros(0, dtype=np.int64)
    pad = len(order)

    def padded(rows: list[list[int]], width: int) -> np.ndarray:
        table = np.full((len(rows), max(width, 1)), pad, dtype=np.int64)
        for r, row in enumerate(rows):
            table[r, : len(row)] = row
        return table

    # Before the first batch an edge's latest row is its last update's: the iteration before's
    # (at the start, every row is log 1).
    latest = [0] * count
    for p, e in enumerate(order.tolist()):
        latest[e] = p
    bounds, reads, previous = [0], [], []
    for batch in batches:
        edges = batch.tolist()
        others = padded([[latest[k] for k in into_lists[src[e]] if k != reverse[e]] for e in edges],
                        degree - 1)
        # Transposed (row, then others, by edge): the sum runs over whole contiguous slices.
        reads.append(np.vstack([pad + 1 + bounds[-1] + np.arange(len(edges)), others.T]))
        previous.append(np.array([latest[e] for e in edges], dtype=np.int64))
        for k, e in enumerate(edges):
            latest[e] = bounds[-1] + k
        bounds.append(bounds[-1] + len(edges))
    return _Plan(src, dst, tuple(batches), tuple(bounds), order, tuple(reads), tuple(previous),
                 padded([[latest[e] for e in row] for row in into_lists], degree),
                 order[pad - count:], {key: latest[e] for e, key in enumerate(directed)})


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
    top = np.maximum.reduce(log_values, axis=-1, keepdims=True)
    if not np.all(top > -np.inf):  # also catches NaN
        raise ValueError("a message or belief has no state with non-zero probability")
    return log_values - (top + np.log(np.add.reduce(np.exp(log_values - top), axis=-1,
                                                    keepdims=True)))


def _log_stack(
    networks: Sequence[PairwiseMarkovNetwork], width: int, order: np.ndarray
) -> np.ndarray:
    """Max-product's tables: every directed edge's log table of every network in ``order`` (edge
    ``e < E`` as given, ``e ≥ E`` the reverse of ``e − E``), ``V × len(order) × width × width``
    (rows: source states), padded with ``-inf`` so that a padded state neither sends nor receives."""
    edges = len(networks[0].edges)
    stack = np.full((len(networks), len(order), width, width), -np.inf)
    for v, network in enumerate(networks):
        for position, e in enumerate(order.tolist()):
            table = network.log_pairwise[e % edges]
            table = table if e < edges else table.T
            stack[v, position, : table.shape[0], : table.shape[1]] = table
    return stack


def _directed(per_edge: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
    """Per-edge (forward, backward) pairs as one list by directed edge (:class:`_Plan`): every
    edge's forward, then every edge's backward."""
    return [forward for forward, _ in per_edge] + [backward for _, backward in per_edge]


def _product_stack(
    scaled: Sequence[Sequence[ScaledTable]], width: int, order: np.ndarray, dtype: np.dtype
) -> np.ndarray:
    """Sum-product's tables for the stacked path, each update's of every network in update order,
    ``V × len(order) × width × width`` in ``dtype`` (rows: source states, padded with 0 so that a
    padded state receives nothing): each batch's tables are a contiguous slice. Laid out by one
    copy from the tables' own padded blocks (:meth:`ScaledTable.padded_tables`)."""
    positions = order.tolist()
    blocks = []
    for per_network in scaled:
        tables = _directed([s.padded_tables(width) for s in per_network])
        blocks += [tables[e] for e in positions]
    return np.concatenate(blocks, dtype=dtype).reshape(len(scaled), len(positions), width, width)


def _views_of(active: Sequence[int]) -> slice | np.ndarray:
    """An index of the networks ``active`` (ascending) that is a slice when it can be, so that
    their part of a table stack is a view rather than a copy: with three views, always."""
    step = active[1] - active[0] if len(active) > 1 else 1
    if all(b - a == step for a, b in zip(active, active[1:], strict=False)):
        return slice(active[0], active[-1] + 1, step)
    return np.array(active)


_STACK_LIMIT = 128
"""Above this many states per node, tables are not stacked per batch (copying the padded stack
costs more than the per-edge matrix-vector products it saves)."""


def _damp(new: np.ndarray, old: np.ndarray, live: np.ndarray, damping: float) -> None:
    """``new`` mixed in place with ``damping`` of ``old`` as probabilities, both normalised over
    the real states (``live``) to a peak of 1."""
    keep_old, keep_new = np.log(damping), np.log1p(-damping)
    old = np.where(live, old, -np.inf)
    fresh = np.where(live, new, -np.inf)
    mixed = np.logaddexp(keep_new + fresh - fresh.max(axis=2, keepdims=True),
                         keep_old + old - old.max(axis=2, keepdims=True))
    mixed[:, ~live] = 0.0
    new[...] = mixed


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
    not change between iterations is laid out once: the stacked tables, and the source's
    evidence as rows after the messages, so that one gather and one sum give an update's input,
    and each update writes its messages' logs in place. A network leaves the batch once it has
    converged, so each stops where a separate run would; the recorded nodes' incoming messages
    are kept per iteration and their beliefs normalised at the end, all at once.

    States are padded to the largest ``K``: a padded state has evidence ``-inf`` (so it sends
    nothing) and its table rows and columns are 0, so it receives nothing either. Messages are
    kept up to a constant factor only — BP's ``α`` does not change beliefs — as
    ``log Σ_i exp(v_i − max v) P_ij``, whose largest entry lies in ``[0, log K]`` because the top
    source state's scaled row peaks at 1: bounded without a per-message normalisation. An
    iteration is then ten array operations per batch (Eq. 13 for a whole batch of ``(i, j)`` of
    every network at once; Eq. 14 at the end). Every table is a ``K × K`` block whatever its
    own size: the products' rounding depends on their sizes, and a stack per batch of its own
    sizes would change the beliefs by ~1e-7. Above :data:`_STACK_LIMIT` states
    (uniform candidates) the products run per table on unpadded tables, one product for all the
    messages of a batch that share a table, the rest of a batch still at once; the products'
    buffers and views are laid out once per set of networks still iterating
    (:func:`_batch_products`): the products are bound by streaming the tables from memory, so
    what an iteration can save is the indexing around them. Sum-product's tables are the
    networks' :class:`ScaledTable` s (made here for a network that does not carry them).
    """
    first = networks[0]
    for other in networks[1:]:
        if other.edges != first.edges or other.sizes != first.sizes:
            raise ValueError("networks solved together need the same edges and state-set sizes")
    plan = _plan_of(first, schedule)
    sizes = first.sizes
    n, width, count, views = first.n_nodes, max(sizes), len(plan.src), len(networks)
    updates = len(plan.order)
    real = np.arange(width)[None, :] < np.array(sizes)[:, None]  # n × K: which padded slots are states
    unary = np.full((views, n, width), -np.inf)
    unary[:, real] = np.concatenate([u for network in networks for u in network.log_unary]
                                    ).reshape(views, -1)
    # Rows (:class:`_Plan`): each update's messages, the pad (log 1), each update's evidence.
    messages = np.zeros((views, 2 * updates + 1, width))
    recorded = np.array(record, dtype=np.int64)
    recorded_into = plan.into[recorded].T
    # Per network the messages into the recorded nodes before the first iteration and after each.
    snapshots: list[list[np.ndarray]] = [[] for _ in range(views)]
    if len(recorded):
        snapshots = [[s] for s in np.take(messages, recorded_into, axis=1)]
    iterations, residual = [0] * views, [0.0] * views
    if count:
        per_edge = mode == "sum" and width > _STACK_LIMIT
        spans = list(zip(plan.bounds, plan.bounds[1:], strict=False))
        # Per directed edge its source's evidence, shifted for sum-product by the table's row maxima.
        evidence = np.take(unary, plan.src, axis=1)
        if mode == "max":
            stack = _log_stack(networks, width, plan.order)
            dtype = np.dtype(np.float64)
        else:
            scaled = [network.scaled_pairwise or [scaled_table(t) for t in network.log_pairwise]
                      for network in networks]
            shifts = [_directed([s.padded_shifts(width) for s in per_network]) for per_network in scaled]
            evidence += np.concatenate([s for per_network in shifts for s in per_network]
                                       ).reshape(views, count, width)
            dtype = np.result_type(*{s.forward.dtype for per_network in scaled for s in per_network})
            if per_edge:
                directed = [_directed([(s.forward, s.backward) for s in per_network])
                            for per_network in scaled]
                uses = [_table_uses([[tables[e] for tables in directed]
                                     for e in plan.order[lo:hi].tolist()]) for lo, hi in spans]
            else:
                stack = _product_stack(scaled, width, plan.order, dtype)

        def tables_of(active: list[int]) -> list:
            if per_edge:
                return [_batch_products(u, active, hi - lo, width, dtype)
                        for u, (lo, hi) in zip(uses, spans, strict=True)]
            chosen = _views_of(active)
            return [stack[chosen, lo:hi] for lo, hi in spans]

        messages[:, updates + 1:] = np.take(evidence, plan.order, axis=1)
        tiny, cut = np.finfo(dtype).tiny, _product_cut(dtype)  # the products' floors (ScaledTable)
        single = cut > -np.inf
        floor = np.log(_TINY)
        final = slice(updates - count, updates)
        final_real = real[plan.dst[plan.final_edges]]
        # Per batch: its gather, its edges' rows before it updates them and (for damping) which
        # slots of its destinations are states.
        steps = [(read, previous, real[plan.dst[batch]] if damping else None)
                 for read, previous, batch in zip(plan.reads, plan.previous, plan.batches, strict=True)]
        residual = [np.inf] * views

        def probabilities(log_messages: np.ndarray) -> np.ndarray:
            # A padded entry is finite (a floored product, or 0), so zeroing it after the exp
            # equals skipping it, at half the cost of a masked exp.
            p = np.exp(log_messages)
            p *= final_real
            p /= np.add.reduce(p, axis=2, keepdims=True)
            return p

        # The networks still iterating: a network that converged leaves the batch, so each stops
        # where a separate run would, and the rest iterate on smaller arrays.
        active, working = list(range(views)), messages
        tables, outputs = tables_of(active), [working[:, lo:hi] for lo, hi in spans]
        # Every message starts at 1: uniform over its real states (then each iteration's end is
        # the next's start).
        start = np.repeat((final_real / np.add.reduce(final_real, axis=1, keepdims=True))[None],
                          views, axis=0)
        for _ in range(max_iterations):
            for (read, previous, live), table, new in zip(steps, tables, outputs, strict=True):
                # The source's evidence and its other incoming messages, summed in that order.
                inputs = np.add.reduce(np.take(working, read, axis=1), axis=1)
                # A node with no state: NaN, caught below.
                inputs -= np.maximum.reduce(inputs, axis=2, keepdims=True)
                if damping:
                    old = np.take(working, previous, axis=1)  # before the update overwrites it
                if mode == "max":
                    np.maximum((table + inputs[..., None]).max(axis=2), floor, out=new)
                else:
                    weights = np.exp(inputs, out=table.weights if per_edge else None, dtype=dtype)
                    if single:
                        weights *= inputs >= cut  # keeps a NaN
                    if per_edge:
                        table.multiply()
                        summed, floored = table.summed, table.floored
                    else:
                        summed = floored = np.matmul(weights[:, :, None, :], table)[:, :, 0, :]
                    # In the tables' precision, then widened as it is written.
                    np.log(np.maximum(summed, tiny, out=floored), out=new)
                if damping:
                    _damp(new, old, live, damping)
            end = probabilities(working[:, final])
            change = np.abs(np.subtract(end, start, out=start), out=start)
            now = np.maximum.reduce(change.reshape(len(active), -1), axis=1).tolist()
            start = end
            if not all(map(math.isfinite, now)):
                raise ValueError("a node has no state with non-zero probability")
            for v, value in zip(active, now, strict=True):
                residual[v] = value
                iterations[v] += 1
            if len(recorded):
                for v, taken in zip(active, np.take(working, recorded_into, axis=1), strict=True):
                    snapshots[v].append(taken)
            going = [value >= tolerance for value in now]
            if not any(going):
                break  # all done: their messages are kept below
            if not all(going):
                # Only the messages (not the evidence rows) of the networks leaving are kept.
                staying = np.array(going)
                leaving = [v for v, g in zip(active, going, strict=True) if not g]
                messages[leaving, :updates] = working[~staying, :updates]
                active = [v for v, g in zip(active, going, strict=True) if g]
                working, start = working[staying], start[staying]
                tables, outputs = tables_of(active), [working[:, lo:hi] for lo, hi in spans]
        messages[active, :updates] = working[:, :updates]
        final_messages = messages[:, final]
        final_messages -= np.where(final_real, final_messages, -np.inf).max(axis=2, keepdims=True)
    incoming = np.add.reduce(np.take(messages, plan.into.T, axis=1), axis=1)
    beliefs = _normalise_rows(unary + incoming)
    histories: list[dict[int, np.ndarray]] = [{} for _ in range(views)]
    if len(recorded):
        counts = [len(s) for s in snapshots]
        incoming = np.add.reduce(np.stack([s for per_view in snapshots for s in per_view]), axis=1)
        kept_beliefs = _normalise_rows(np.repeat(unary[:, recorded], counts, axis=0) + incoming)
        ends = np.cumsum(counts).tolist()
        histories = [{int(i): np.exp(kept_beliefs[end - c:end, r, : sizes[i]])  # iterations+1 × K
                      for r, i in enumerate(recorded.tolist())}
                     for c, end in zip(counts, ends, strict=True)]
    return [
        BeliefPropagationResult(
            [beliefs[v, i, :k] for i, k in enumerate(sizes)], iterations[v],
            residual[v] < tolerance or not count, residual[v],
            _RowMessages(messages[v], plan.keys, sizes), histories[v], mode,
        )
        for v in range(views)
    ]


class _RowMessages(Mapping[tuple[int, int], np.ndarray]):
    """A loopy run's messages, each cut from its row of the run's message array when asked for
    (most callers read none of them)."""

    def __init__(self, rows: np.ndarray, keys: Mapping[tuple[int, int], int],
                 sizes: Sequence[int]) -> None:
        self._rows, self._keys, self._sizes = rows, keys, sizes

    def __getitem__(self, key: tuple[int, int]) -> np.ndarray:
        return self._rows[self._keys[key], : self._sizes[key[1]]].copy()

    def __iter__(self) -> Iterator[tuple[int, int]]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


TableUses = list[tuple[np.ndarray, list[tuple[int, int]], int | None]]


def _table_uses(matrices: list[list[np.ndarray]]) -> TableUses:
    """A batch's per-edge tables (``matrices[k][v]``: edge ``k`` of the batch, network ``v``) as
    each table object with the ``(network, edge)`` messages that multiply by it, and the edge
    when they are that one edge in every network (else ``None``): those messages are one matrix
    product, so a table streams from memory once per batch. Temporal links do not depend on the
    view's priors, and a uniform grid over the whole frame gives all four joints one link table."""
    uses: dict[int, tuple[np.ndarray, list[tuple[int, int]]]] = {}
    for k, per_network in enumerate(matrices):
        for v, matrix in enumerate(per_network):
            uses.setdefault(id(matrix), (matrix, []))[1].append((v, k))
    networks = len(matrices[0])
    return [(matrix, pairs, pairs[0][1] if len(pairs) == networks
             and all(k == pairs[0][1] for _, k in pairs) else None)
            for matrix, pairs in uses.values()]


class _BatchProducts(NamedTuple):
    """A batch's products for the networks still iterating, laid out once per set of networks:
    the products read ``weights`` and write ``summed`` (``V × B × K``, whose padded columns no
    product writes and stay 0), each bound to its views of them, so that an iteration pays for
    neither indexing nor gathers where the messages sit in place."""

    weights: np.ndarray
    summed: np.ndarray
    floored: np.ndarray  # ``summed`` floored at the least normal; its log is the new messages
    in_place: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # (weights, table, result) views
    gathered: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # (table, networks, edges)

    def multiply(self) -> None:
        """``summed`` from ``weights``: every message's product by its table."""
        for given, matrix, result in self.in_place:
            np.matmul(given, matrix, out=result)
        for matrix, vs, ks in self.gathered:
            rows, columns = matrix.shape
            self.summed[vs, ks, :columns] = self.weights[vs, ks, :rows] @ matrix


def _batch_products(uses: TableUses, active: Sequence[int], batch_size: int, width: int,
                    dtype: np.dtype) -> _BatchProducts:
    """:class:`_BatchProducts` of the networks ``active`` (their indices in the batch of all).

    A table with one message (of the networks still iterating) is a vector-matrix product, with
    several one matrix product: the two round differently, and a message's rows of a matrix
    product do not depend on the other rows. A table of one edge in every network needs no
    gather: its weights and its results are strided views."""
    shape = (len(active), batch_size, width)
    weights, summed, floored = np.empty(shape, dtype), np.zeros(shape, dtype), np.empty(shape, dtype)
    position = {v: a for a, v in enumerate(active)}
    every = 0 if len(active) == 1 else slice(None)  # all the networks still iterating
    in_place, gathered = [], []
    for matrix, pairs, edge in uses:
        rows, columns = matrix.shape
        if edge is not None:
            in_place.append((weights[every, edge, :rows], matrix, summed[every, edge, :columns]))
            continue
        kept = [(position[v], k) for v, k in pairs if v in position]
        if len(kept) == 1:
            ((v, k),) = kept
            in_place.append((weights[v, k, :rows], matrix, summed[v, k, :columns]))
        elif kept:
            vs, ks = np.array(kept).T
            gathered.append((matrix, vs, ks))
    return _BatchProducts(weights, summed, floored, in_place, gathered)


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
