"""The statistics of the sensitivity analysis: Spearman's rank correlation (SciPy's, or the
same number from average ranks in numpy) and the worst-case deviation."""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vlm.sensitivity.sampling import FloatArray, Parameter

__all__ = ["WorstCase", "rank_correlation", "worst_case"]


def _average_ranks(a: FloatArray) -> FloatArray:
    """Ranks 1..n, ties sharing their average rank (as scipy.stats.rankdata)."""
    _, inverse, counts = np.unique(a, return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    average = ends - (counts - 1) / 2.0
    return np.asarray(average[inverse.reshape(-1)], dtype=np.float64)


def rank_correlation(x: npt.ArrayLike, y: npt.ArrayLike, *, method: str = "auto") -> float:
    """Spearman's rank correlation of ``x`` and ``y`` (ties get average ranks).

    ``method``: ``"scipy"`` (``scipy.stats.spearmanr``), ``"numpy"`` (the Pearson
    correlation of the average ranks, the same number) or ``"auto"`` (SciPy if installed).
    NaN if either is constant or has fewer than two values.
    """
    xa = np.asarray(x, dtype=np.float64).ravel()
    ya = np.asarray(y, dtype=np.float64).ravel()
    if xa.shape != ya.shape:
        raise ValueError(f"x and y must have the same length, got {xa.size} and {ya.size}")
    if method not in ("auto", "scipy", "numpy"):
        raise ValueError(f"method = {method!r}: must be 'auto', 'scipy' or 'numpy'")
    if xa.size < 2 or np.all(xa == xa[0]) or np.all(ya == ya[0]):
        return math.nan
    if method in ("auto", "scipy"):
        try:
            stats = importlib.import_module("scipy.stats")
        except ImportError:
            if method == "scipy":
                raise
        else:
            return float(stats.spearmanr(xa, ya)[0])
    rx, ry = _average_ranks(xa), _average_ranks(ya)
    return float(np.corrcoef(rx, ry)[0, 1])


@dataclass(frozen=True)
class WorstCase:
    """The run with the largest deviation of one output from the reference."""

    deviation: float
    run: int
    setting: dict[str, float]


def worst_case(design: FloatArray, params: tuple[Parameter, ...], change: FloatArray, rows: npt.NDArray[np.bool_]) -> WorstCase | None:
    if not np.any(rows):
        return None
    idx = int(np.flatnonzero(rows)[np.argmax(np.abs(change[rows]))])
    return WorstCase(
        deviation=float(abs(change[idx])),
        run=idx,
        setting={p.symbol: float(design[idx, j]) for j, p in enumerate(params)},
    )
