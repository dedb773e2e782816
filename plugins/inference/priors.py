"""Learned body-configuration priors ``P_ij(s_i, s_j)`` per view, on a grid of the person's frame.

Positions are normalised to the person before they meet the grid: the origin is the midpoint of
the two shoulders and the unit is the shoulder width *as seen frontally*. At inference both come
from the shoulder-girdle estimate (which a face-based estimator makes frontally, from the face's
position and size). The shipped tables are trained in that same frame: true joints normalised by
the girdle recorded on the training clips (``person_frame: girdle`` in their header); the older
truth frame (the true shoulders, the unit being the true 3D shoulder width projected at their
depth, ``f · width / Z``) is kept for training without recorded candidates, but a girdle ~0.8× too
narrow then misplaces every prior. The grid is uniform in these units and a position off the grid
takes its nearest grid point (Gao & Shi, §2.2 and Fig. 3).

Tables are stored as ``.npz`` files holding a JSON header (format, version, view, grid, method,
training clips) and one ``N_s × N_s`` probability table per joint pair.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter

FORMAT = "motion-workbench.arm-priors"
FORMAT_VERSION = 1

ARM_PAIRS: tuple[tuple[str, str], ...] = (
    ("shoulder_l", "elbow_l"),
    ("elbow_l", "wrist_l"),
    ("shoulder_r", "elbow_r"),
    ("elbow_r", "wrist_r"),
)
"""The joint pairs with a learned prior: the upper and lower arm of each side."""

VIEWS: tuple[str, ...] = ("front", "left", "right")

TRAINING_CLIPS: tuple[str, ...] = (
    "walk", "run", "jump", "kick", "spin", "spinkick", "backflip", "cartwheel", "crawl", "roll",
    "getup_facedown", "getup_faceup",
)
"""Clips priors may be trained on; ``punch``, ``dance_a`` and ``dance_b`` are held out."""


@dataclass(frozen=True)
class PersonFrame:
    """The person's image frame: ``origin`` (pixels, the shoulder midpoint) and ``unit`` (pixels per
    frontal shoulder width)."""

    origin: np.ndarray
    unit: float

    @classmethod
    def from_shoulders(cls, shoulder_l: np.ndarray, shoulder_r: np.ndarray) -> PersonFrame:
        """The frame of a shoulder-girdle estimate (its width is the frontal shoulder width)."""
        left, right = np.asarray(shoulder_l, float), np.asarray(shoulder_r, float)
        return cls(origin=(left + right) / 2.0, unit=float(np.linalg.norm(left - right)))

    def normalise(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - self.origin) / self.unit


@dataclass(frozen=True)
class PriorGrid:
    """A uniform grid of the normalised image plane: ``x`` from ``x_min`` to ``x_max`` and ``y``
    from ``y_min`` to ``y_max`` (y down, like the image), ``step`` apart."""

    x_min: float = -2.1
    x_max: float = 2.1
    y_min: float = -1.8
    y_max: float = 1.8
    step: float = 0.3

    @property
    def shape(self) -> tuple[int, int]:
        """Grid points along y and along x."""
        return (
            int(round((self.y_max - self.y_min) / self.step)) + 1,
            int(round((self.x_max - self.x_min) / self.step)) + 1,
        )

    @property
    def n_points(self) -> int:
        rows, cols = self.shape
        return rows * cols

    def points(self) -> np.ndarray:
        """All grid points (``N_s × 2``, normalised ``x, y``), in index order."""
        rows, cols = self.shape
        ys, xs = np.mgrid[0:rows, 0:cols]
        return np.stack([self.x_min + xs.ravel() * self.step, self.y_min + ys.ravel() * self.step], 1)

    def index(self, points: np.ndarray) -> np.ndarray:
        """Index of the nearest grid point of each normalised point (``K × 2``); points off the grid
        take the nearest point on its border."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        rows, cols = self.shape
        col = np.clip(np.rint((p[:, 0] - self.x_min) / self.step), 0, cols - 1).astype(np.int64)
        row = np.clip(np.rint((p[:, 1] - self.y_min) / self.step), 0, rows - 1).astype(np.int64)
        return row * cols + col

    def as_dict(self) -> dict[str, float]:
        return {"x_min": self.x_min, "x_max": self.x_max, "y_min": self.y_min, "y_max": self.y_max,
                "step": self.step}


@dataclass
class ArmPriors:
    """The priors of one view: per joint pair ``(i, j)`` of :data:`ARM_PAIRS` an ``N_s × N_s`` table
    ``P_ij`` over grid points that sums to 1. Tables are not changed once made (learning makes new
    priors), so their marginals are computed once."""

    view: str
    grid: PriorGrid
    tables: dict[tuple[str, str], np.ndarray]
    method: str
    training_clips: list[str] = field(default_factory=list)
    details: dict[str, object] = field(default_factory=dict)
    _log_marginals: dict[str, np.ndarray] = field(default_factory=dict, init=False, repr=False, compare=False)
    _log_tables: dict[tuple[str, str], np.ndarray] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @classmethod
    def uniform(cls, view: str, grid: PriorGrid | None = None) -> ArmPriors:
        """Every pair of grid points equally likely, ``P_ij = 1 / N_s²`` (Eq. 9 of Gao & Shi)."""
        grid = grid or PriorGrid()
        n = grid.n_points
        tables = {pair: np.full((n, n), 1.0 / n**2) for pair in ARM_PAIRS}
        return cls(view=view, grid=grid, tables=tables, method="uniform")

    def log_pair(self, pair: tuple[str, str], points_i: np.ndarray, points_j: np.ndarray) -> np.ndarray:
        """``log P_ij`` of every pair of normalised candidate positions (``Ka × Kb``)."""
        return self.log_pair_of_cells(pair, self.grid.index(points_i), self.grid.index(points_j))

    def log_pair_of_cells(self, pair: tuple[str, str], cells_i: np.ndarray, cells_j: np.ndarray) -> np.ndarray:
        """:meth:`log_pair` of positions already on the grid (their :meth:`PriorGrid.index`): a
        frame's cells serve every view of the same grid."""
        if pair not in self._log_tables:
            # The log of the whole table once: numpy's log of an entry does not depend on the
            # array it is taken in, so this equals the log of the entries looked up.
            self._log_tables[pair] = np.log(self.tables[pair])
        # Rows, then columns of them: a third of the time of one 2-D fancy index, and C-ordered
        # like it (``[:, cells_j]`` would not be), so that BP sums in the same order.
        return self._log_tables[pair][cells_i].take(cells_j, axis=1)

    def log_marginal(self, joint: str, points: np.ndarray) -> np.ndarray:
        """``log P(s_i)`` of normalised positions: the marginal of ``P_ij`` over the other joint,
        averaged over the tables that hold the joint."""
        return self.log_marginal_of_cells(joint, self.grid.index(points))

    def log_marginal_of_cells(self, joint: str, cells: np.ndarray) -> np.ndarray:
        """:meth:`log_marginal` of positions already on the grid (their :meth:`PriorGrid.index`)."""
        if joint not in self._log_marginals:
            marginals = []
            for pair, table in self.tables.items():
                if joint == pair[0]:
                    marginals.append(table.sum(axis=1))
                elif joint == pair[1]:
                    marginals.append(table.sum(axis=0))
            if not marginals:
                raise KeyError(f"no prior table holds joint {joint!r}")
            self._log_marginals[joint] = np.log(np.mean(marginals, axis=0))
        return self._log_marginals[joint][cells]

    def header(self) -> dict[str, object]:
        return {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "view": self.view,
            "grid": self.grid.as_dict(),
            "normalisation": "origin: shoulder midpoint; unit: frontal shoulder width",
            "method": self.method,
            "training_clips": list(self.training_clips),
            "pairs": [list(pair) for pair in self.tables],
            "details": self.details,
        }

    def save(self, path: str | Path) -> None:
        # Stored relative to uniform (× N_s²) in float16: three significant digits are plenty for a
        # prior and the files stay small; loading renormalises. Cells the feedback rule divided by
        # T many times would underflow to 0 (log −∞): they are kept at float16's least normal value.
        n = self.grid.n_points
        tiny = np.finfo(np.float16).tiny
        arrays = {
            f"{i}__{j}": np.maximum(table * n**2, tiny).astype(np.float16)
            for (i, j), table in self.tables.items()
        }
        np.savez_compressed(Path(path), header=np.array(json.dumps(self.header())), **arrays)

    @classmethod
    def load(cls, path: str | Path) -> ArmPriors:
        """Read a table file written by :meth:`save`; raises ``ValueError`` naming what is wrong."""
        with np.load(Path(path), allow_pickle=False) as data:
            if "header" not in data:
                raise ValueError(f"{path} is not a prior table file (no header)")
            header = json.loads(str(data["header"]))
            if header.get("format") != FORMAT or header.get("version") != FORMAT_VERSION:
                raise ValueError(
                    f"{path} has format {header.get('format')!r} version {header.get('version')!r}, "
                    f"expected {FORMAT!r} version {FORMAT_VERSION}"
                )
            grid = PriorGrid(**header["grid"])
            tables = {}
            for i, j in header["pairs"]:
                table = data[f"{i}__{j}"].astype(np.float64)
                if table.shape != (grid.n_points, grid.n_points):
                    raise ValueError(f"{path}: table {i}-{j} has shape {table.shape}, grid needs "
                                     f"{(grid.n_points, grid.n_points)}")
                tables[(i, j)] = table / table.sum()
        return cls(view=header["view"], grid=grid, tables=tables, method=header["method"],
                   training_clips=list(header["training_clips"]), details=dict(header["details"]))


def histogram_priors(
    positions: Mapping[str, np.ndarray],
    grid: PriorGrid,
    *,
    smoothing: float = 1.0,
    floor: float = 1e-3,
    length_mix: float = 0.0,
) -> dict[tuple[str, str], np.ndarray]:
    """Estimate ``P_ij`` directly from true joint positions: a smoothed, floored 2D histogram.

    The truth variant of Gao & Shi's learning (§2.2): instead of punishing wrong estimates, count
    how often each pair of grid points holds the true joints together. A table over absolute
    positions only knows the poses it saw (arms swinging by the body, for walks and kicks); the
    ``length_mix`` share goes to a model that knows only how long the limb is, ``g(|s_j − s_i|)``
    (the smoothed histogram of the true pairs' distances, in any direction), so that a raised arm
    or a punch, unseen in training, keeps the probability of a limb of the right length.

    Parameters
    ----------
    positions : mapping of str to ndarray
        Per joint, the normalised true positions ``T × 2`` (the same ``T`` frames for every joint).
    grid : PriorGrid
        The grid of the tables.
    smoothing : float
        Standard deviation, in grid steps, of the Gaussian that blurs the 4-D histogram (over the
        positions of both joints), so that nearby configurations share their evidence.
    floor : float
        Share of the probability mass spread uniformly, so that no configuration is impossible.
    length_mix : float
        Share of the probability mass given to the direction-free limb-length model.

    Returns
    -------
    dict
        Per pair of :data:`ARM_PAIRS`, an ``N_s × N_s`` table summing to 1.
    """
    if floor < 0 or length_mix < 0 or floor + length_mix > 1:
        raise ValueError(f"floor {floor} and length_mix {length_mix} must be shares summing to ≤ 1")
    rows, cols = grid.shape
    n = grid.n_points
    points = grid.points()
    # Distances between grid points, in grid steps: the length model's argument.
    distance = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2) / grid.step
    tables = {}
    for first, second in ARM_PAIRS:
        counts = np.zeros((n, n))
        np.add.at(counts, (grid.index(positions[first]), grid.index(positions[second])), 1.0)
        if smoothing > 0:
            counts = gaussian_filter(counts.reshape(rows, cols, rows, cols), smoothing, mode="constant")
            counts = counts.reshape(n, n)
        total = counts.sum()
        table = counts / total if total > 0 else np.full((n, n), 1.0 / n**2)
        mixed = (1.0 - floor - length_mix) * table + floor / n**2
        if length_mix > 0:
            lengths = np.linalg.norm(positions[second] - positions[first], axis=1) / grid.step
            # The lengths' histogram in quarter steps, blurred like the table (at least half a
            # step, the grid's own rounding), read at every pair of cells' distance.
            bins = np.arange(0.0, distance.max() + 1.0, 0.25)
            density = np.histogram(lengths, bins=np.append(bins, bins[-1] + 0.25))[0].astype(float)
            density = gaussian_filter(density, max(smoothing, 0.5) / 0.25, mode="constant")
            length_table = np.interp(distance, bins, density)
            if length_table.sum() > 0:
                mixed += length_mix * length_table / length_table.sum()
            else:
                mixed += length_mix / n**2
        tables[(first, second)] = mixed
    return tables


def punish_invalid_pairs(
    table: np.ndarray,
    estimated_i: np.ndarray,
    estimated_j: np.ndarray,
    valid: np.ndarray,
    grid: PriorGrid,
    factor: float,
) -> np.ndarray:
    """One learning pass of Gao & Shi's Eqs. (10)-(11) on a pair's table.

    Every estimated pair ``(s_i, s_j)`` (normalised positions, ``T × 2`` each) that is not a valid
    body configuration divides its grid cell's probability by ``factor`` (``T > 1`` in the paper;
    once per occurrence), then the table is renormalised to sum to 1.
    """
    if factor <= 1.0:
        raise ValueError(f"the punishment factor T must be > 1, got {factor}")
    invalid = ~np.asarray(valid, dtype=bool)
    hits = np.zeros(table.shape)
    np.add.at(hits, (grid.index(estimated_i[invalid]), grid.index(estimated_j[invalid])), 1.0)
    punished = table * np.power(factor, -hits)
    return punished / punished.sum()


def valid_configuration(
    estimated: Sequence[np.ndarray], truth: Sequence[np.ndarray], tolerance: np.ndarray
) -> np.ndarray:
    """Whether each estimated pair is a valid body configuration: every one of its joints
    (``T × 2`` pixel arrays, estimate and truth in the same order) within ``tolerance`` (``T``, pixels)
    of the truth."""
    ok = np.ones(len(tolerance), dtype=bool)
    for est, true in zip(estimated, truth, strict=True):
        ok &= np.linalg.norm(np.asarray(est) - np.asarray(true), axis=1) <= tolerance
    return ok


def default_prior_paths() -> dict[str, Path]:
    """The trained tables shipped with the plugin, per view."""
    here = Path(__file__).parent / "priors"
    return {view: here / f"{view}.npz" for view in VIEWS}


def check_training_clips(clips: Iterable[str]) -> list[str]:
    """The clip names, refusing any that is held out for evaluation."""
    names = list(clips)
    held_out = [name for name in names if name not in TRAINING_CLIPS]
    if held_out:
        raise ValueError(
            f"clips {held_out} are not training clips (allowed: {', '.join(TRAINING_CLIPS)})"
        )
    return names
