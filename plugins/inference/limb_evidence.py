"""The evidence of a body part: motion-energy pixels in its cardboard rectangle.

A limb between joint positions ``a`` and ``b`` is a rectangle of width ``w`` whose axis is the
segment ``a → b`` (Gao & Shi, Fig. 2(c), after Ju et al.'s cardboard people). Its evidence ``E`` is the
number of motion-energy pixels inside it, mapped to a likelihood by the logistic of Eq. (5).

The exact definition both counters implement: pixel ``(row r, column c)`` has its centre at
``p = (x, y) = (c, r)`` and is inside when ``−ε ≤ (p − a)·u ≤ |b − a| + ε`` and
``|(p − a)·n| ≤ w / 2 + ε``, with ``u`` the unit vector along the limb, ``n`` its normal and
``ε =`` :data:`BORDER`; a zero-length limb contains no pixel. Centres on the border itself are thus
inside, and the two counters' rounding errors (~1e-13 px) cannot split them.

:func:`limb_pixel_counts` evaluates every candidate pair of a limb at once: a rectangle meets each
image row (or column, whichever it spans fewer of) in one interval of pixels, counted in O(1) from
prefix sums along that row, so a pair costs one vectorised step per row it spans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_CHUNK_ELEMENTS = 1 << 16

BORDER = 1e-9
"""Pixels: the rectangle is grown by this much on every side, so that a pixel centre lying exactly
on its border (common with integer candidate grids) is inside for both counters alike."""


@dataclass(frozen=True)
class MotionPixelSums:
    """Prefix sums of a binary mask along its rows and along its columns (computed once per frame).

    ``rows[r, c]`` is the number of set pixels in row ``r`` left of column ``c``; ``columns`` is the
    same for the transposed mask.
    """

    rows: np.ndarray
    columns: np.ndarray

    @classmethod
    def from_mask(cls, mask: np.ndarray) -> MotionPixelSums:
        binary = np.asarray(mask) != 0
        if binary.ndim != 2:
            raise ValueError(f"expected an H×W mask, got shape {binary.shape}")

        def prefix(image: np.ndarray) -> np.ndarray:
            out = np.zeros((image.shape[0], image.shape[1] + 1), dtype=np.int32)
            np.cumsum(image, axis=1, dtype=np.int32, out=out[:, 1:])
            return out

        return cls(rows=prefix(binary), columns=prefix(binary.T))

    @property
    def shape(self) -> tuple[int, int]:
        return self.rows.shape[0], self.rows.shape[1] - 1


def _row_bounds(slope: np.ndarray, cross: np.ndarray, low: float | np.ndarray, high: float | np.ndarray):
    """For the constraint ``low ≤ slope·dx + cross·dy ≤ high`` of each pair: the bounds on ``dx`` in
    the row at offset ``dy``, as ``(first + dy·step, last + dy·step)``, and the range
    ``[dy_lo, dy_hi]`` of rows it allows, which is finite only when it does not involve ``dx``
    (``slope == 0``; ``cross`` is then ±1, the pair's direction being a unit vector)."""
    flat = slope == 0
    safe = np.where(flat, 1.0, slope)
    low = np.broadcast_to(low, slope.shape)
    high = np.broadcast_to(high, slope.shape)
    rising = slope > 0
    first = np.where(flat, -np.inf, np.where(rising, low, high) / safe)
    last = np.where(flat, np.inf, np.where(rising, high, low) / safe)
    step = np.where(flat, 0.0, -cross / safe)
    cross_sign = np.where(cross < 0, -1.0, 1.0)
    dy_lo = np.where(flat, np.minimum(low * cross_sign, high * cross_sign), -np.inf)
    dy_hi = np.where(flat, np.maximum(low * cross_sign, high * cross_sign), np.inf)
    return first, last, step, dy_lo, dy_hi


def _count_by_rows(prefix: np.ndarray, a: np.ndarray, b: np.ndarray, half_width: float) -> np.ndarray:
    """Pixels inside each rectangle ``a[p] → b[p]`` (P×2, x along a row, y the row), summing one
    row interval at a time from the row prefix sums ``prefix`` (H×(W+1))."""
    height, width = prefix.shape[0], prefix.shape[1] - 1
    delta = b - a
    length = np.hypot(delta[:, 0], delta[:, 1])
    ux, uy = delta[:, 0] / length, delta[:, 1] / length
    nx, ny = -uy, ux
    # A row at offset dy from a meets the rectangle where 0 ≤ ux·dx + uy·dy ≤ length and
    # |nx·dx + ny·dy| ≤ w/2: two intervals of dx, linear in dy, whose intersection is counted.
    half_width = half_width + BORDER
    along = _row_bounds(ux, uy, -BORDER, length + BORDER)
    across = _row_bounds(nx, ny, -half_width, half_width)
    extent_y = np.abs(uy) * (length + 2 * BORDER) + np.abs(ny) * 2.0 * half_width
    centre_y = a[:, 1] + delta[:, 1] / 2.0
    top = np.maximum.reduce([centre_y - extent_y / 2.0, a[:, 1] + along[3], a[:, 1] + across[3]])
    bottom = np.minimum.reduce([centre_y + extent_y / 2.0, a[:, 1] + along[4], a[:, 1] + across[4]])
    first_row = np.clip(np.ceil(top), 0, height - 1).astype(np.int64)
    last_row = np.clip(np.floor(bottom), -1, height - 1).astype(np.int64)
    n_rows = last_row - first_row + 1
    counts = np.zeros(len(a), dtype=np.int64)
    order = np.argsort(n_rows, kind="stable")
    flat_prefix = prefix.ravel()
    start = 0
    while start < len(order):
        # Pairs sorted by the rows they span and chunked, so that the padded (pairs × rows) block
        # stays in cache and wastes little on short rectangles.
        probe = int(n_rows[order[min(len(order) - 1, start + 63)]])
        stop = min(len(order), start + max(64, _CHUNK_ELEMENTS // max(probe, 1)))
        chunk = order[start:stop]
        start = stop
        span = int(n_rows[chunk[-1]])
        if span <= 0:
            continue
        rows = first_row[chunk, None] + np.arange(span)[None, :]
        dy = rows - a[chunk, 1, None]
        x0 = a[chunk, 0, None]
        lo = np.maximum(along[0][chunk, None] + dy * along[2][chunk, None],
                        across[0][chunk, None] + dy * across[2][chunk, None])
        hi = np.minimum(along[1][chunk, None] + dy * along[2][chunk, None],
                        across[1][chunk, None] + dy * across[2][chunk, None])
        lo += x0
        hi += x0
        col_lo = np.ceil(np.clip(lo, 0, width, out=lo), out=lo).astype(np.int64)
        col_hi = np.floor(np.clip(hi, -1, width - 1, out=hi), out=hi).astype(np.int64) + 1
        # Rows past a pair's last row (padding, or beyond a flat constraint's band) count nothing.
        valid = (rows <= last_row[chunk, None]) & (col_hi > col_lo)
        base = np.minimum(rows, height - 1) * (width + 1)
        row_counts = flat_prefix[base + np.where(valid, col_hi, 0)]
        row_counts -= flat_prefix[base + np.where(valid, col_lo, 0)]
        counts[chunk] = row_counts.sum(axis=1)
    return counts


def limb_pixel_counts(
    sums: MotionPixelSums | np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    width: float,
    max_length: float = np.inf,
) -> np.ndarray:
    """Motion-energy pixels ``E`` in the limb rectangle of every candidate pair.

    Parameters
    ----------
    sums : MotionPixelSums or ndarray
        The motion-energy image ``E_τ`` (Eq. 2 of Gao & Shi), or its prefix sums.
    starts : ndarray
        ``Ka × 2`` candidate positions ``(x, y)`` of the proximal joint (e.g. the elbow).
    ends : ndarray
        ``Kb × 2`` candidate positions of the distal joint (e.g. the wrist).
    width : float
        Width of the cardboard rectangle in pixels.
    max_length : float
        Pairs farther apart than this are not evaluated (their count is 0): no limb is that long.

    Returns
    -------
    ndarray
        ``Ka × Kb`` int64 counts, by the exact definition of the module docstring.

    Examples
    --------
    >>> mask = np.zeros((20, 20), np.uint8); mask[5:15, 8:12] = 1
    >>> limb_pixel_counts(mask, np.array([[10.0, 4.0]]), np.array([[10.0, 16.0]]), width=3.0)
    array([[30]])
    """
    if not isinstance(sums, MotionPixelSums):
        sums = MotionPixelSums.from_mask(sums)
    a_points = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    b_points = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    counts = np.zeros((len(a_points), len(b_points)), dtype=np.int64)
    if counts.size == 0:
        return counts
    delta = b_points[None, :, :] - a_points[:, None, :]
    length = np.hypot(delta[..., 0], delta[..., 1])
    ia, ib = np.nonzero((length > 0) & (length <= max_length))
    if len(ia) == 0:
        return counts
    a, b = a_points[ia], b_points[ib]
    d = b - a
    pair_length = length[ia, ib]
    # Scan whichever of rows or columns the rectangle spans fewer of.
    rows_spanned = np.abs(d[:, 1]) + width * np.abs(d[:, 0]) / pair_length
    columns_spanned = np.abs(d[:, 0]) + width * np.abs(d[:, 1]) / pair_length
    along_rows = rows_spanned <= columns_spanned
    half_width = width / 2.0
    by_rows, by_columns = np.nonzero(along_rows)[0], np.nonzero(~along_rows)[0]
    values = np.zeros(len(ia), dtype=np.int64)
    if len(by_rows):
        values[by_rows] = _count_by_rows(sums.rows, a[by_rows], b[by_rows], half_width)
    if len(by_columns):
        # The transposed mask turns columns into rows; swapping x and y mirrors the rectangle with it.
        values[by_columns] = _count_by_rows(
            sums.columns, a[by_columns][:, ::-1], b[by_columns][:, ::-1], half_width
        )
    counts[ia, ib] = values
    return counts


def limb_band_contrast(
    sums: MotionPixelSums | np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    width: float,
    max_length: float = np.inf,
) -> np.ndarray:
    """Set pixels inside each limb rectangle less those in the two flanking strips of its width
    on either side, per the limb's area: a limb is a band of the mask, a torso a blob that fills the
    flanks as well. ``Ka × Kb`` floats; pairs longer than ``max_length`` give 0."""
    if not isinstance(sums, MotionPixelSums):
        sums = MotionPixelSums.from_mask(sums)
    inside = limb_pixel_counts(sums, starts, ends, width, max_length)
    with_flanks = limb_pixel_counts(sums, starts, ends, 3.0 * width, max_length)
    return inside - (with_flanks - inside) / 2.0


def limb_pixel_counts_brute_force(
    mask: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    width: float,
    max_length: float = np.inf,
) -> np.ndarray:
    """The same counts as :func:`limb_pixel_counts`, one pair at a time: test every pixel centre
    of the rectangle's bounding box against the rectangle and sum the mask there (the baseline)."""
    binary = np.asarray(mask) != 0
    height, image_width = binary.shape
    a_points = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    b_points = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    counts = np.zeros((len(a_points), len(b_points)), dtype=np.int64)
    half = width / 2.0
    for i, a in enumerate(a_points):
        for j, b in enumerate(b_points):
            delta = b - a
            length = float(np.hypot(*delta))
            if length == 0 or length > max_length:
                continue
            u = delta / length
            n = np.array([-u[1], u[0]])
            corners = np.array([a + half * n, a - half * n, b + half * n, b - half * n])
            x0, y0 = np.clip(np.floor(corners.min(axis=0)).astype(int) - 1, 0, None)
            x1 = min(int(np.ceil(corners[:, 0].max())) + 1, image_width - 1)
            y1 = min(int(np.ceil(corners[:, 1].max())) + 1, height - 1)
            if x1 < x0 or y1 < y0:
                continue
            ys, xs = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
            px, py = xs - a[0], ys - a[1]
            along = px * u[0] + py * u[1]
            across = px * n[0] + py * n[1]
            inside = (
                (along >= -BORDER) & (along <= length + BORDER) & (np.abs(across) <= half + BORDER)
            )
            counts[i, j] = int(np.count_nonzero(binary[y0 : y1 + 1, x0 : x1 + 1] & inside))
    return counts


def log_limb_likelihood(counts: np.ndarray, scale: float, offset: float = 0.0) -> np.ndarray:
    """``log P(x_i|s_i)`` of Eq. (5) of Gao & Shi, ``P = 1 / (1 + exp(−(E − offset) / C))``.

    ``scale`` is the paper's normalisation coefficient ``C`` (in pixels); ``offset`` shifts the
    logistic so that a limb needs about ``offset`` motion pixels to be more likely than not (with
    ``offset = 0`` every limb has ``P ≥ 1/2``, as in the paper).

    Examples
    --------
    >>> np.round(np.exp(log_limb_likelihood(np.array([0, 10, 40]), scale=10.0, offset=10.0)), 3)
    array([0.269, 0.5  , 0.953])
    """
    if scale <= 0:
        raise ValueError(f"the logistic scale C must be positive, got {scale}")
    z = (np.asarray(counts, dtype=np.float64) - offset) / scale
    return -np.logaddexp(0.0, -z)
