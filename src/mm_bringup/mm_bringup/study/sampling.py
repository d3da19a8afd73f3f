"""Draw a study's samples: independent draws, a Latin hypercube (scipy.stats.qmc) or a full grid.

Every continuous distribution is sampled through its inverse CDF (scipy.stats) from uniform numbers
in [0, 1): `random` draws them with numpy's PCG64 from the study seed, `lhs` takes them from one
stratum per sample and dimension, `grid` puts continuous axes at the midpoints of `points` equal
probability strata (a uniform axis: its end points and the evenly spaced values between).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from scipy import stats
from scipy.stats import qmc

from mm_bringup.study.spec import Distribution, StudySpec, grid_axis_length


def _frozen(d: Distribution) -> Any:
    """The scipy.stats frozen distribution of a continuous `d`."""
    a = d.args
    if d.kind == "uniform":
        return stats.uniform(loc=a[0], scale=a[1] - a[0])
    if d.kind == "loguniform":
        return stats.loguniform(a[0], a[1])
    if d.kind == "normal":
        return stats.norm(loc=a[0], scale=a[1])
    if d.kind == "lognormal":
        return stats.lognorm(s=a[1], scale=a[0])
    mean, std, low, high = a
    return stats.truncnorm((low - mean) / std, (high - mean) / std, loc=mean, scale=std)


def value_at(d: Distribution, u: float, index: int) -> Any:
    """The value of `d` at the uniform number `u` in [0, 1) (sample number `index` for ``values``)."""
    if d.kind == "values":
        return d.args[index]
    if d.kind == "choice":
        return d.args[min(int(u * len(d.args)), len(d.args) - 1)]
    return float(_frozen(d).ppf(u))


def _uniforms(spec: StudySpec) -> np.ndarray:
    """(samples, dimensions) numbers in [0, 1) for the random and LHS samplers."""
    n, dims = spec.samples, max(1, len(spec.vary))
    rng = np.random.default_rng(spec.seed)
    if spec.sampler == "lhs":
        return qmc.LatinHypercube(d=dims, rng=rng).random(n)
    return rng.random((n, dims))


def _grid_axis(d: Distribution, points: int) -> list[Any]:
    if d.kind in ("choice", "values"):
        return list(d.args)
    if d.kind == "uniform":
        return [float(v) for v in np.linspace(d.args[0], d.args[1], points)] if points > 1 else \
            [0.5 * (d.args[0] + d.args[1])]
    return [float(_frozen(d).ppf((i + 0.5) / points)) for i in range(points)]


def draw(spec: StudySpec) -> list[dict[str, Any]]:
    """One mapping {varied key: value} per sample, in sample order; the same spec gives the same values."""
    if spec.sampler == "grid":
        axes = [_grid_axis(d, grid_axis_length(d, spec.grid_points)) for d in spec.vary]
        return [{d.key: _plain(v) for d, v in zip(spec.vary, combo)} for combo in itertools.product(*axes)]
    u = _uniforms(spec)
    return [{d.key: _plain(value_at(d, float(u[i, j]), i)) for j, d in enumerate(spec.vary)}
            for i in range(spec.samples)]


def _plain(value: Any) -> Any:
    """Numpy scalars as Python ones (for YAML, JSON and Parquet)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"non-finite sampled value {value}")
    return value
