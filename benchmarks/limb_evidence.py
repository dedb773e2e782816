"""Limb evidence speed: the row-interval counter against the per-pair brute force; prints JSON.

The scene is paper 000's inner loop at the uniform-grid extreme: a 320 × 240 motion-energy image,
candidates every 8 px over a 160 × 160 px person region (400 per joint), every elbow × wrist pair
within the longest forearm. The brute force runs on a sample of the same pairs (its speed per pair
does not depend on how many there are) and must give the same counts.

``energy_and_foreground_band`` times the model's evidence of such a limb on a still camera — the
energy's counts and a foreground's band contrast (widths w and 3w) — as separate calls and as one
:func:`limb_counts` pass.

Run: ``.venv/bin/python benchmarks/limb_evidence.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

from plugins.inference.limb_evidence import (
    Limb,
    MotionPixelSums,
    limb_band_contrast,
    limb_counts,
    limb_pixel_counts,
    limb_pixel_counts_brute_force,
)


def scene(rng: np.random.Generator) -> np.ndarray:
    """Motion energy of a moving person: thick random strokes in the person region, plus noise."""
    mask = (rng.random((240, 320)) < 0.02).astype(np.uint8)
    for _ in range(12):
        a, b = rng.uniform([80, 40], [240, 200], (2, 2)).astype(int)
        cv2.line(mask, tuple(int(v) for v in a), tuple(int(v) for v in b), 1, int(rng.integers(4, 12)))
    return mask


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--width", type=float, default=8.0, help="limb rectangle width, px")
    parser.add_argument("--max-length", type=float, default=48.0, help="longest limb, px")
    parser.add_argument("--brute-pairs", type=int, default=3000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    mask = scene(rng)
    xs, ys = np.meshgrid(np.arange(80, 240, 8), np.arange(40, 200, 8))
    grid = np.stack([xs.ravel(), ys.ravel()], 1).astype(np.float64)
    lengths = np.linalg.norm(grid[:, None] - grid[None], axis=2)
    evaluated = int(np.count_nonzero((lengths > 0) & (lengths <= args.max_length)))

    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        sums = MotionPixelSums.from_mask(mask)
        fast = limb_pixel_counts(sums, grid, grid, args.width, args.max_length)
        times.append(time.perf_counter() - start)
    fast_s = float(np.median(times))

    ia, ib = np.nonzero((lengths > 0) & (lengths <= args.max_length))
    pick = rng.choice(len(ia), size=min(args.brute_pairs, len(ia)), replace=False)
    start = time.perf_counter()
    brute = np.array([
        limb_pixel_counts_brute_force(mask, grid[i][None], grid[j][None], args.width)[0, 0]
        for i, j in zip(ia[pick], ib[pick], strict=True)
    ])
    brute_s = time.perf_counter() - start

    # The model's evidence of a limb with a foreground: the energy's count and the foreground's
    # band contrast (widths w and 3w), apart and in one shared pass.
    foreground = scene(rng)
    energy_sums, foreground_sums = MotionPixelSums.from_mask(mask), MotionPixelSums.from_mask(foreground)
    apart, shared = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        limb_pixel_counts(energy_sums, grid, grid, args.width, args.max_length)
        limb_band_contrast(foreground_sums, grid, grid, args.width, args.max_length)
        apart.append(time.perf_counter() - start)
        start = time.perf_counter()
        limb_counts(
            [(energy_sums, args.width), (foreground_sums, args.width), (foreground_sums, 3.0 * args.width)],
            [Limb(grid, grid, args.max_length)],
        )
        shared.append(time.perf_counter() - start)

    all_start = time.perf_counter()
    limb_pixel_counts(MotionPixelSums.from_mask(mask), grid, grid, args.width)
    all_pairs_s = time.perf_counter() - all_start
    report = {
        "image": [320, 240],
        "candidates_per_joint": len(grid),
        "pairs_evaluated": evaluated,
        "fast": {"seconds": round(fast_s, 4), "pairs_per_s": round(evaluated / fast_s)},
        "brute_force": {"pairs_timed": len(pick), "pairs_per_s": round(len(pick) / brute_s)},
        "speedup": round((evaluated / fast_s) / (len(pick) / brute_s), 1),
        "identical_on_sample": bool(np.array_equal(fast[ia[pick], ib[pick]], brute)),
        "energy_and_foreground_band": {
            "apart_seconds": round(float(np.median(apart)), 4),
            "one_pass_seconds": round(float(np.median(shared)), 4),
        },
        "all_pairs_without_length_limit": {
            "pairs": len(grid) ** 2, "seconds": round(all_pairs_s, 3),
            "pairs_per_s": round(len(grid) ** 2 / all_pairs_s),
        },
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
