"""The cases of a sweep: the sampled parameter values crossed with the choices.

Deterministic from the spec alone (its seed), so every engine and every resumed run sees
the same numbered cases. Per choice combination, sample 0 is the nominal rig.
"""
from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from .spec import SweepSpec


@dataclass(frozen=True)
class Case:
    """One closed-loop run of a sweep."""

    case: int                       # number, unique in the sweep
    values: tuple[float, ...]       # SI, in the order of SweepSpec.parameters
    choice: tuple[tuple[str, Any], ...]    # (key, option) per SweepSpec.choices
    nominal: bool                   # the rig file's values
    seed: int                       # the sensor noise's seed

    def value_map(self, spec: SweepSpec) -> dict[str, float]:
        return {p.name: v for p, v in zip(spec.parameters, self.values)}


def unit_samples(spec: SweepSpec) -> np.ndarray:
    """(n, d) points of the unit cube (grid, Latin hypercube or plain random draws)."""
    d = len(spec.parameters)
    if spec.method == 'grid':
        axis = np.linspace(0.0, 1.0, spec.points)
        return np.array(list(itertools.product(axis, repeat=d)))
    rng = np.random.default_rng(spec.seed)
    if spec.method == 'lhs':
        from scipy.stats import qmc
        return qmc.LatinHypercube(d=d, rng=rng).random(spec.cases)
    return rng.random((spec.cases, d))


def to_values(spec: SweepSpec, u: np.ndarray) -> np.ndarray:
    """Unit-cube points to parameter values [SI] (a grid spans each interval evenly)."""
    from scipy.stats import norm
    out = np.empty_like(u)
    for j, p in enumerate(spec.parameters):
        if p.distribution == 'normal' and spec.method != 'grid':
            mid = 0.5 * (p.low + p.high)
            out[:, j] = mid + p.sigma * norm.ppf(np.clip(u[:, j], 1e-12, 1 - 1e-12))
        else:
            out[:, j] = p.low + u[:, j] * (p.high - p.low)
    return out


def case_seed(spec: SweepSpec, number: int) -> int:
    """The noise seed of case ``number``: independent of the engine and of the order."""
    return int(np.random.SeedSequence([spec.seed, number]).generate_state(1)[0])


def cases(spec: SweepSpec) -> Iterator[Case]:
    """Every case of the sweep, in number order."""
    values = to_values(spec, unit_samples(spec))
    nominal = tuple(p.nominal for p in spec.parameters)
    keys = [k for k, _ in spec.choices]
    number = 0
    for combo in itertools.product(*(opts for _, opts in spec.choices)):
        choice = tuple(zip(keys, combo))
        for row in (nominal, *map(tuple, values)):
            yield Case(number, tuple(float(v) for v in row), choice,
                       row is nominal, case_seed(spec, number))
            number += 1


def count(spec: SweepSpec) -> int:
    """How many cases :func:`cases` yields."""
    per = spec.points ** len(spec.parameters) if spec.method == 'grid' else spec.cases
    combos = int(np.prod([len(o) for _, o in spec.choices])) if spec.choices else 1
    return combos * (per + 1)
