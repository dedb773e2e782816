"""The evidence of a body part: motion-energy pixels in its cardboard rectangle.

A limb between joint positions ``a`` and ``b`` is a rectangle of width ``w`` whose axis is the
segment ``a → b`` (Gao & Shi, Fig. 2(c), after Ju et al.'s cardboard people). Its evidence ``E`` is the
number of motion-energy pixels inside it, mapped to a likelihood by the logistic of Eq. (5).

The exact definition both counters implement: pixel ``(row r, column c)`` has its centre at
``p = (x, y) = (c, r)`` and is inside when ``−ε ≤ (p − a)·u ≤ |b − a| + ε`` and
``|(p − a)·n| ≤ w / 2 + ε``, with ``u`` the unit vector along the limb, ``n`` its normal and
``ε =`` :data:`BORDER`; a zero-length limb contains no pixel. Centres on the border itself are thus
inside, and the two counters' rounding errors (~1e-13 px) cannot split them.

:func:`limb_counts` evaluates every candidate pair of a limb at once: a rectangle meets each
image row (or column, whichever it spans fewer of) in one interval of pixels, counted in O(1) from
prefix sums along that row, so a pair costs one vectorised step per row it spans. The intervals
are worked out once per shape — pairs whose rectangles differ by an integer translation, as all
pairs of one offset on a candidate grid do, share them — and once for every image counted (the
motion energy and the foreground sample the same rectangles).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

_CHUNK_ELEMENTS = 1 << 16

BORDER = 1e-9
"""Pixels: the rectangle is grown by this much on every side, so that a pixel centre lying exactly
on its border (common with integer candidate grids) is inside for both counters alike."""


MARGIN = 64
"""Pixels: how far out of the image a rectangle may reach and be counted without padding the
prefix sums anew for the call."""


@dataclass(frozen=True)
class MotionPixelSums:
    """Prefix sums of a binary mask along its rows and along its columns (computed once per frame).

    ``rows[r, c]`` is the number of set pixels in row ``r`` left of column ``c``; ``columns`` is the
    same for the transposed mask. Both live in one flat ``table``, each padded by ``margin`` lines
    of zeros before and after and ``margin`` prefix columns on either side (0 before the line, its
    total after): a line's count over any columns within the padding is one subtraction.
    """

    table: np.ndarray
    shape: tuple[int, int]
    margin: int = MARGIN

    @classmethod
    def from_mask(cls, mask: np.ndarray, margin: int = MARGIN) -> MotionPixelSums:
        binary = np.asarray(mask) != 0
        if binary.ndim != 2:
            raise ValueError(f"expected an H×W mask, got shape {binary.shape}")
        # A line's count fits in 16 bits for any image narrower than 32768 pixels.
        dtype = np.int16 if max(binary.shape) < 2**15 else np.int32
        sums = cls(np.zeros(_table_size(binary.shape, margin), dtype), binary.shape, margin)
        # Each block's lines are the rows of the mask or of its transpose, and a line's prefix sums
        # are the differences of two consecutive rows of the image's integral (32-bit: any image of
        # fewer than 2³¹ pixels): OpenCV's integral costs a tenth of numpy's cumulative sums.
        pixels = binary.view(np.uint8)
        for block, image in zip(sums._blocks(), (pixels, cv2.transpose(pixels)), strict=True):
            lines, ends = image.shape[0], image.shape[1] + 1
            integral = cv2.integral(image)
            inside = block[margin : margin + lines]
            np.subtract(integral[1:], integral[:-1], out=inside[:, margin : margin + ends], casting="unsafe")
            inside[:, margin + ends :] = inside[:, margin + ends - 1 : margin + ends]
        return sums

    def _blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """The padded row and column prefix sums as 2-D views of ``table``."""
        height, width = self.shape
        rows_size = (height + 2 * self.margin) * (width + 1 + 2 * self.margin)
        return (self.table[:rows_size].reshape(height + 2 * self.margin, -1),
                self.table[rows_size:].reshape(width + 2 * self.margin, -1))

    @property
    def rows(self) -> np.ndarray:
        block = self._blocks()[0]
        return block[self.margin : self.margin + self.shape[0], self.margin : self.margin + self.shape[1] + 1]

    @property
    def columns(self) -> np.ndarray:
        block = self._blocks()[1]
        return block[self.margin : self.margin + self.shape[1], self.margin : self.margin + self.shape[0] + 1]

    def padded(self, margin: int) -> MotionPixelSums:
        """The same sums padded by ``margin`` instead."""
        if margin == self.margin:
            return self
        return MotionPixelSums.from_mask(np.diff(self.rows, axis=1), margin)


def _table_size(shape: tuple[int, int], margin: int) -> int:
    height, width = shape
    return ((height + 2 * margin) * (width + 1 + 2 * margin)
            + (width + 2 * margin) * (height + 1 + 2 * margin))


def _row_bounds(slope: np.ndarray, cross: np.ndarray, low: float | np.ndarray, high: float | np.ndarray):
    """For the constraint ``low ≤ slope·dx + cross·dy ≤ high`` of each pair: the bounds on ``dx`` in
    the row at offset ``dy``, as ``(first + dy·step, last + dy·step)``, and the range
    ``[dy_lo, dy_hi]`` of rows it allows, which is finite only when it does not involve ``dx``
    (``slope == 0``; ``cross`` is then ±1, the pair's direction being a unit vector)."""
    flat = slope == 0
    safe = np.where(flat, 1.0, slope)
    rising = slope > 0
    first = np.where(flat, -np.inf, np.where(rising, low, high) / safe)
    last = np.where(flat, np.inf, np.where(rising, high, low) / safe)
    step = np.where(flat, 0.0, -cross / safe)
    cross_sign = np.where(cross < 0, -1.0, 1.0)
    dy_lo = np.where(flat, np.minimum(low * cross_sign, high * cross_sign), -np.inf)
    dy_hi = np.where(flat, np.maximum(low * cross_sign, high * cross_sign), np.inf)
    return first, last, step, dy_lo, dy_hi


@dataclass(frozen=True)
class _Shapes:
    """Rectangles in their scan frame (x along the scanned lines, y across them), each placed at
    the fractional part ``origin`` of its start: lines and columns are relative to the start's
    integer part, so that every pair with the same shape and fraction shares them."""

    # (first, last, step) of _row_bounds, first and last shifted by the origin's x, for
    # 0 ≤ (p − a)·u ≤ length and for |(p − a)·n| ≤ w / 2.
    along: tuple[np.ndarray, np.ndarray, np.ndarray]
    across: tuple[np.ndarray, np.ndarray, np.ndarray]
    origin_y: np.ndarray
    columns: tuple[np.ndarray, np.ndarray]  # the bounding box's columns, a pixel wider
    first_line: np.ndarray
    n_lines: np.ndarray
    first_line_f: np.ndarray  # first_line as float64
    n_lines_f: np.ndarray  # n_lines as float64
    last_step: np.ndarray  # n_lines − 1 as float64, at least 0

    @classmethod
    def of(cls, origin: np.ndarray, delta: np.ndarray, half_width: np.ndarray) -> _Shapes:
        length = np.hypot(delta[:, 0], delta[:, 1])
        ux, uy = delta[:, 0] / length, delta[:, 1] / length
        nx, ny = -uy, ux
        # A line at offset dy from a meets the rectangle where 0 ≤ ux·dx + uy·dy ≤ length and
        # |nx·dx + ny·dy| ≤ w/2: two intervals of dx, linear in dy, whose intersection is counted.
        half_width = half_width + BORDER
        along = _row_bounds(ux, uy, -BORDER, length + BORDER)
        across = _row_bounds(nx, ny, -half_width, half_width)
        extent_x = np.abs(ux) * (length + 2 * BORDER) + np.abs(nx) * 2.0 * half_width
        extent_y = np.abs(uy) * (length + 2 * BORDER) + np.abs(ny) * 2.0 * half_width
        centre = origin + delta / 2.0
        top = np.maximum(np.maximum(centre[:, 1] - extent_y / 2.0, origin[:, 1] + along[3]),
                         origin[:, 1] + across[3])
        bottom = np.minimum(np.minimum(centre[:, 1] + extent_y / 2.0, origin[:, 1] + along[4]),
                            origin[:, 1] + across[4])
        first_line = np.ceil(top).astype(np.int64)
        n_lines = np.maximum(np.floor(bottom).astype(np.int64) - first_line + 1, 0)
        # A pixel inside is inside the bounding box: bounding the intervals by it (a pixel wider)
        # changes no count and tames a near-flat constraint's huge values.
        columns = (np.floor(centre[:, 0] - extent_x / 2.0) - 1.0, np.ceil(centre[:, 0] + extent_x / 2.0) + 1.0)
        x0 = origin[:, 0]
        return cls(
            (along[0] + x0, along[1] + x0, along[2]), (across[0] + x0, across[1] + x0, across[2]),
            origin[:, 1], columns, first_line, n_lines,
            first_line.astype(np.float64), n_lines.astype(np.float64),
            np.maximum(n_lines - 1, 0).astype(np.float64),
        )

    def offsets(
        self, shapes: np.ndarray, span: int, stride: np.ndarray, base: np.ndarray | None = None
    ) -> np.ndarray:
        """Per line ``first_line + i`` (``i < span``) of each shape of ``shapes``, the ends of the
        columns ``[lo, hi)`` inside as offsets ``line · stride + column`` from the start's integer
        line and column (plus ``base``, per shape, when given), ``2 × span × len(shapes)``; a line
        that meets none (past the shape's own lines included) has ``hi == lo`` at a column of the
        bounding box on one of the shape's lines (its first, when it has none)."""
        # All in float64, whose integers are exact: no mixed-type passes, no masked writes (both
        # slow). Lines past a shape's own repeat its last one, so that every offset stays within
        # the padding, and are emptied.
        step = _STEPS[:span] if span <= len(_STEPS) else np.arange(span, dtype=np.float64)[:, None]
        lines = np.minimum(step, self.last_step[shapes])
        lines += self.first_line_f[shapes]
        dy = lines - self.origin_y[shapes]
        along = dy * self.along[2][shapes]
        across = dy * self.across[2][shapes]
        lo = along + self.along[0][shapes]
        np.maximum(lo, across + self.across[0][shapes], out=lo)
        hi = np.add(along, self.along[1][shapes], out=along)
        np.minimum(hi, np.add(across, self.across[1][shapes], out=across), out=hi)
        # The bounding box's columns are integers: clamping after rounding is clamping before. A
        # lo past the box (a line that meets nothing) stops at the box's end, as hi does.
        end = self.columns[1][shapes] + 1.0
        np.ceil(lo, out=lo)
        np.maximum(lo, self.columns[0][shapes], out=lo)
        np.minimum(lo, end, out=lo)
        np.floor(hi, out=hi)
        hi += 1.0
        np.minimum(hi, end, out=hi)
        inside = np.subtract(hi, lo, out=hi)
        np.maximum(inside, 0.0, out=inside)
        inside *= step < self.n_lines_f[shapes]
        start = np.multiply(lines, stride, out=lines)
        if base is not None:
            start += base
        lo += start
        out = np.empty((2, span, len(shapes)), dtype=np.int64)
        out[0] = lo
        np.add(lo, inside, out=out[1], casting="unsafe")
        return out


_STEPS = np.arange(1 << 12, dtype=np.float64)[:, None]
"""Line steps ``0, 1, …`` of :meth:`_Shapes.offsets` (a column: lines × shapes)."""


def _fraction_classes(points: np.ndarray) -> np.ndarray:
    """Index of each point's fractional part among the distinct ones."""
    fraction = np.ascontiguousarray(points - np.floor(points))
    _, classes = np.unique(fraction.view(np.complex128).ravel(), return_inverse=True)
    return classes


def _pairs_distinct(
    start_class: np.ndarray, end_class: np.ndarray, first_start: np.ndarray, first_end: np.ndarray
) -> bool:
    """Whether no two pairs of the limbs (their starts and ends from ``first_start[k]`` and
    ``first_end[k]`` on) have both fractions alike, so that no two share a shape: all starts
    differ and so do each limb's ends, or the other way round (two limbs' wrists may be one
    detected hand, their elbows never)."""
    def each_limb_distinct(classes: np.ndarray, bounds: np.ndarray) -> bool:
        limb = np.repeat(np.arange(len(bounds) - 1), np.diff(bounds))
        return len(np.unique(limb * (int(classes.max()) + 1) + classes)) == len(classes)

    return bool(
        (start_class.max() + 1 == len(start_class) and each_limb_distinct(end_class, first_end))
        or (end_class.max() + 1 == len(end_class) and each_limb_distinct(start_class, first_start))
    )


def _shape_groups(
    start_floor: np.ndarray, end_floor: np.ndarray, a_index: np.ndarray, b_index: np.ndarray,
    start_class: np.ndarray, end_class: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Group pairs (start ``a_index[p]``, end ``b_index[p]``) whose rectangle is the same up to an
    integer translation: the same fractional part of the start (its class) and of the end and the
    same integer offset ``end_floor − start_floor``, hence bit-identical ``b − a``. Returns a pair
    of each group and each pair's group, or ``None`` when the keys would not fit in 64 bits.

    A pair's key is the sum of one number of its start and one of its end, both worked out per
    point: the offset ``(dx, dy)`` is ``dx · n_dy + dy`` of the points' own codes ``x · n_dy + y``."""
    low = end_floor.min(axis=0) - start_floor.max(axis=0)
    spread = end_floor.max(axis=0) - start_floor.min(axis=0) - low + 1
    n_end_classes = int(end_class.max()) + 1
    n_cells = float(spread[0]) * float(spread[1])
    n_keys = (float(start_class.max()) + 1.0) * n_end_classes * n_cells
    if n_keys >= 2**62:
        return None
    n_cells, n_dy = int(n_cells), int(spread[1])
    start_key = start_class * (n_end_classes * n_cells) - start_floor[:, 0] * n_dy - start_floor[:, 1]
    start_key -= int(low[0]) * n_dy + int(low[1])
    end_key = end_class * n_cells + end_floor[:, 0] * n_dy + end_floor[:, 1]
    key = start_key[a_index]
    key += end_key[b_index]
    if n_keys > 8 * len(key):
        _, member, group = np.unique(key, return_index=True, return_inverse=True)
        return member, group
    # Few possible keys (a regular grid of candidates): number them without sorting.
    used = np.zeros(int(n_keys), dtype=bool)
    used[key] = True
    group = (np.cumsum(used) - 1)[key]
    member = np.empty(int(group.max()) + 1, dtype=np.int64)
    member[group] = np.arange(len(key))
    return member, group


def _span_chunks(spans: np.ndarray, weights: np.ndarray):
    """``(start, stop, span)`` of consecutive runs of ``spans`` (sorted ascending) with ``weights``
    pairs each: a run's padded block (its pairs × its longest span) stays in cache, and its spans
    differ little (a run of at least :data:`_MIN_RUN` pairs keeps the calls few)."""
    total = np.cumsum(weights)
    start = 0
    while start < len(spans):
        done = total[start - 1] if start else 0
        padded = (total[start:] - done) * spans[start:]
        fits = start + max(1, int(np.searchsorted(padded, _CHUNK_ELEMENTS, "right")))
        alike = int(np.searchsorted(spans, _SPAN_SPREAD * spans[start] + 2, "right"))
        enough = int(np.searchsorted(total, done + _MIN_RUN, "left")) + 1
        stop = min(fits, max(alike, enough), len(spans))
        yield start, stop, int(spans[stop - 1])
        start = stop


_MIN_RUN = 256
_SPAN_SPREAD = 1.25


def _margin_needed(shapes: _Shapes, by_columns: np.ndarray, start_floor: np.ndarray,
                   shape: tuple[int, int]) -> int:
    """A padding of the prefix sums within which every line a pair reads lies: the pairs' starts
    (where a line that meets nothing reads) and their rectangles' lines and box columns, bounded
    per scan direction by the extremes of the starts and of the shapes taken apart."""
    height, width = shape
    reach = 0.0
    for columns, n_lines, ends in ((False, height, width), (True, width, height)):
        mine = by_columns == columns
        if not mine.any():
            continue
        line, column = start_floor[:, 0 if columns else 1], start_floor[:, 1 if columns else 0]
        line_lo, line_hi, column_lo, column_hi = line.min(), line.max(), column.min(), column.max()
        first, count = shapes.first_line[mine], shapes.n_lines[mine]
        reach = max(
            reach, -line_lo, line_hi - (n_lines - 1), -column_lo, column_hi - ends,
            -(line_lo + first.min()), line_hi + (first + np.maximum(count, 1)).max() - n_lines,
            -(column_lo + shapes.columns[0][mine].min()),
            column_hi + shapes.columns[1][mine].max() + 1 - ends,
        )
    return int(np.ceil(reach))


def _count_pairs(
    images: list[MotionPixelSums], layers: list[tuple[int, int]], half_widths: np.ndarray,
    starts: np.ndarray, ends: np.ndarray, a_index: np.ndarray, b_index: np.ndarray,
    classes: tuple[np.ndarray, np.ndarray] | None,
) -> np.ndarray:
    """Pixels inside each rectangle ``starts[a_index[p]] → ends[b_index[p]]`` per layer ``(image,
    half width)`` (indices into ``images`` and ``half_widths``), ``len(layers) × P``. ``classes``
    (each start's and each end's fraction class, :func:`_fraction_classes`) lets pairs of one
    shape share its lines (:func:`_shape_groups`); ``None``: each pair is its own shape.

    Each pair scans whichever of rows or columns it spans fewer of (the columns are the rows of
    the transposed image, the pair mirrored with it). The lines' intervals are found once per
    shape as offsets into the padded prefix sums (:class:`MotionPixelSums`); a pair's count in
    each image of that width is then the sum of two gathers at its start's own offset. All that
    depends on a pair alone is worked out per point (its start's offset) or per shape."""
    height, width = images[0].shape
    n_pairs, n_widths = len(a_index), len(half_widths)
    start_floor = np.floor(starts).astype(np.int64)
    groups = None if classes is None else _shape_groups(
        start_floor, np.floor(ends).astype(np.int64), a_index, b_index, *classes
    )
    if groups is None:
        first_a, first_b, group = a_index, b_index, None
    else:
        first_a, first_b, group = a_index[groups[0]], b_index[groups[0]], groups[1]
    # The shapes, width-major: shape w · n_shapes + g is group g at width w.
    n_shapes = len(first_a)
    a = np.tile(starts[first_a], (n_widths, 1))
    delta = np.tile(ends[first_b], (n_widths, 1)) - a
    half_width = np.repeat(half_widths, n_shapes)
    length = np.hypot(delta[:, 0], delta[:, 1])
    rows_spanned = np.abs(delta[:, 1]) + 2.0 * half_width * np.abs(delta[:, 0]) / length
    columns_spanned = np.abs(delta[:, 0]) + 2.0 * half_width * np.abs(delta[:, 1]) / length
    by_columns = rows_spanned > columns_spanned
    scan_a = np.where(by_columns[:, None], a[:, ::-1], a)
    scan_delta = np.where(by_columns[:, None], delta[:, ::-1], delta)
    shapes = _Shapes.of(scan_a - np.floor(scan_a), scan_delta, half_width)
    needed = _margin_needed(shapes, by_columns, start_floor, (height, width))
    margin = max([image.margin for image in images] + [needed])
    tables = [image.padded(margin).table for image in images]
    row_stride, column_stride = width + 1 + 2 * margin, height + 1 + 2 * margin
    stride = np.where(by_columns, column_stride, row_stride)
    # Each start's offset in the row sums and in the column sums (the table's second block).
    start_row = (start_floor[:, 1] + margin) * row_stride + start_floor[:, 0] + margin
    start_column = ((height + 2 * margin) * row_stride
                    + (start_floor[:, 0] + margin) * column_stride + start_floor[:, 1] + margin)
    pair_row, pair_column = start_row[a_index], start_column[a_index]
    counts = np.zeros((len(layers), n_pairs), dtype=np.int64)
    # A rectangle holds at most every pixel: summed in 32 bits where that cannot overflow (twice
    # as fast as numpy's default 64).
    total_dtype = np.int32 if height * width < 2**31 else np.int64
    for w in range(n_widths):
        mine = [(k, tables[image]) for k, (image, layer_width) in enumerate(layers) if layer_width == w]
        offset = w * n_shapes
        columns_w = by_columns[offset : offset + n_shapes]
        base = np.where(columns_w if group is None else columns_w[group], pair_column, pair_row)
        for chunk, pairs, span, rank in _runs(shapes.n_lines[offset : offset + n_shapes], group):
            if span <= 0:
                continue
            shape_ids = chunk + offset
            if rank is not None:  # several pairs of a shape: its lines' offsets serve them all
                offsets = shapes.offsets(shape_ids, span, stride[shape_ids])
                offsets = offsets[:, :, rank]
                offsets += base[pairs]
            else:  # each shape one pair's, in the same order
                offsets = shapes.offsets(shape_ids, span, stride[shape_ids], base[pairs])
            for k, table in mine:
                ends_read = np.take(table, offsets)
                counts[k, pairs] = np.subtract(ends_read[1], ends_read[0], out=ends_read[1]).sum(
                    axis=0, dtype=total_dtype
                )
    return counts


def _runs(n_lines: np.ndarray, group: np.ndarray | None):
    """The runs :func:`_count_pairs` counts at once among shapes of ``n_lines`` lines each, the
    pairs' shapes ``group`` (``None``: shape ``p`` is pair ``p``'s): ``(shapes, pairs, span,
    position)``, ``position`` each pair's shape among the run's shapes (``None`` when each shape
    is one pair's, in the same order). Few pairs, each its own shape, make one run; more go by
    span (:func:`_span_chunks`), each shape's pairs together."""
    if group is None and len(n_lines) <= _FEW_PAIRS:
        run = np.arange(len(n_lines))
        yield run, run, int(n_lines.max()), None
        return
    shape_order = np.argsort(n_lines, kind="stable")
    if group is None:
        pair_order, pairs_per_shape = shape_order, np.ones(len(n_lines), dtype=np.int64)
        pair_bounds = np.arange(len(n_lines) + 1)
        shape_rank = None
    else:
        rank = np.empty_like(shape_order)
        rank[shape_order] = np.arange(len(shape_order))
        # Stable sorts of 16-bit keys are radix sorts: linear in the pairs.
        shape_rank = rank[group]
        key_type = np.int16 if len(rank) < 2**15 else np.int64
        pair_order = np.argsort(shape_rank.astype(key_type), kind="stable")
        shape_rank = shape_rank[pair_order]
        pairs_per_shape = np.bincount(group, minlength=len(n_lines))[shape_order]
        pair_bounds = np.concatenate([[0], np.cumsum(pairs_per_shape)])
    for start, stop, span in _span_chunks(n_lines[shape_order], pairs_per_shape):
        low, high = pair_bounds[start], pair_bounds[stop]
        several = shape_rank is not None and high - low > stop - start
        yield (shape_order[start:stop], pair_order[low:high], span,
               shape_rank[low:high] - start if several else None)


_FEW_PAIRS = 64
"""Up to this many pairs (a refined girdle's few upper arms), :func:`limb_counts` does not look
for pairs of one shape and counts each width's in one run: finding and sorting them costs more
than counting them."""


_ROUNDING = 1e-12
"""Relative error far above that of ``x² + y²`` and of ``hypot`` (a few 1e-16)."""


def _pairs_within(starts: np.ndarray, ends: np.ndarray, max_length: float) -> np.ndarray:
    """Flat indices ``start · len(ends) + end`` of the pairs ``0 < hypot(Δx, Δy) ≤ max_length``.

    ``hypot`` is taken only of the pairs whose ``Δx² + Δy²`` lies within rounding of
    ``max_length²``: for all others the squares decide alike, at a tenth of the cost."""
    across = ends[None, :, 0] - starts[:, None, 0]
    down = ends[None, :, 1] - starts[:, None, 1]
    squared = across * across
    squared += down * down
    limit = max_length * max_length
    kept = squared <= limit * (1.0 - _ROUNDING)
    unsure = np.flatnonzero(~kept & (squared < limit * (1.0 + _ROUNDING)))
    kept.ravel()[unsure] = np.hypot(across.ravel()[unsure], down.ravel()[unsure]) <= max_length
    kept &= (across != 0) | (down != 0)
    return np.flatnonzero(kept)


class Limb(NamedTuple):
    """The candidate pairs of one limb: every ``Ka × 2`` start (``x, y``) with every ``Kb × 2``
    end, those farther apart than ``max_length`` left out (no limb is that long)."""

    starts: np.ndarray
    ends: np.ndarray
    max_length: float = np.inf


def limb_counts(
    layers: Sequence[tuple[MotionPixelSums | np.ndarray, float]], limbs: Sequence[Limb]
) -> list[np.ndarray]:
    """Set pixels of each layer's image in its rectangles of its width, for every candidate pair of
    each limb: per limb, ``len(layers) × Ka × Kb`` int64 counts by the exact definition of the
    module docstring (0 for pairs left out).

    One pass for them all: the layers of one width share the rectangles' geometry, so that one
    image more (the motion energy and a foreground sample the same limbs) costs two gathers a
    line, and the widths and limbs share the set-up. Images must have one size; a layer's image
    is the same object as another's to share its prefix sums."""
    images: list[MotionPixelSums] = []
    image_of: dict[int, int] = {}
    widths: list[float] = []
    layer_index = []
    for image, layer_width in layers:
        if id(image) not in image_of:
            image_of[id(image)] = len(images)
            images.append(image if isinstance(image, MotionPixelSums) else MotionPixelSums.from_mask(image))
        if layer_width not in widths:
            widths.append(layer_width)
        layer_index.append((image_of[id(image)], widths.index(layer_width)))
    if len({image.shape for image in images}) > 1:
        raise ValueError(f"images of different sizes: {[image.shape for image in images]}")
    starts = [np.asarray(limb.starts, dtype=np.float64).reshape(-1, 2) for limb in limbs]
    ends = [np.asarray(limb.ends, dtype=np.float64).reshape(-1, 2) for limb in limbs]
    # Each limb's pairs, as indices into all limbs' starts and ends.
    first_start = np.cumsum([0] + [len(points) for points in starts])
    first_end = np.cumsum([0] + [len(points) for points in ends])
    pairs, ia, ib = [], [], []
    for k, limb in enumerate(limbs):
        kept = _pairs_within(starts[k], ends[k], limb.max_length)
        i, j = np.divmod(kept, len(ends[k]))
        pairs.append(kept)
        ia.append(i + first_start[k])
        ib.append(j + first_end[k])
    all_starts, all_ends = np.concatenate(starts), np.concatenate(ends)
    a_index, b_index = np.concatenate(ia), np.concatenate(ib)
    values = np.zeros((len(layers), 0), dtype=np.int64)
    half_widths = np.asarray(widths, dtype=np.float64) / 2.0
    if 0 < len(a_index) <= _FEW_PAIRS:  # no sharing worth looking for: each pair its own shape
        values = _count_pairs(
            images, layer_index, half_widths, all_starts, all_ends, a_index, b_index, None
        )
    elif len(a_index):
        start_class, end_class = _fraction_classes(all_starts), _fraction_classes(all_ends)
        distinct = _pairs_distinct(start_class, end_class, first_start, first_end)
        values = _count_pairs(
            images, layer_index, half_widths, all_starts, all_ends, a_index, b_index,
            None if distinct else (start_class, end_class),
        )
    out, done = [], 0
    for k, kept in enumerate(pairs):
        counts = np.zeros((len(layers), len(starts[k]) * len(ends[k])), dtype=np.int64)
        counts[:, kept] = values[:, done : done + len(kept)]
        done += len(kept)
        out.append(counts.reshape(len(layers), len(starts[k]), len(ends[k])))
    return out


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
    return limb_counts([(sums, width)], [Limb(starts, ends, max_length)])[0][0]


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
    inside, with_flanks = limb_counts([(sums, width), (sums, 3.0 * width)], [Limb(starts, ends, max_length)])[0]
    return band_contrast(inside, with_flanks)


def band_contrast(inside: np.ndarray, with_flanks: np.ndarray) -> np.ndarray:
    """:func:`limb_band_contrast` from the counts in the limb's rectangle and in the one three
    times as wide: ``inside − (with_flanks − inside) / 2``."""
    return twice_band_contrast(inside, with_flanks) / 2.0


def twice_band_contrast(inside: np.ndarray, with_flanks: np.ndarray) -> np.ndarray:
    """Twice :func:`band_contrast`, ``3 · inside − with_flanks``: an integer for integer counts
    (the contrast is a half-integer, exactly this over 2), so a caller can tabulate by it."""
    return 3 * inside - with_flanks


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
