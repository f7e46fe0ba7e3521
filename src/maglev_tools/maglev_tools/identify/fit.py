"""The physical parameters from averaged spectra: output error on the sampled physical
model in the frequency domain (no ROS).

At every excited bin the model (:func:`.model.response`) maps the measured inputs (the
commands the plant got and the load) to the outputs; the residual is the measured mean
output minus the model's, divided by the standard deviation of that mean
(:mod:`.spectra`), over the four outputs, real and imaginary parts. The inputs are known
exactly (the commands are what the controller sent, the load what the injector applied),
so the noise is in the outputs only, and averaging whole periods of a periodic excitation
takes out what the feedback makes of it: the closed loop does not bias the estimate as it
does a time-domain equation error (the estimate is consistent as the periods grow). The
fit (scipy's trust-region least squares) works on the log of each value relative to the
input rig's; the confidence intervals are 1.96 standard deviations from the Jacobian at
the optimum, with the residual's own scale (reduced chi-square) where it exceeds 1.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from maglev_plant.rig import Rig
from maglev_tools.identify.model import NAMES, PARAMETERS, response, rig_with, values_of
from maglev_tools.identify.spectra import IdentifyError, Spectra


@dataclass(frozen=True)
class Estimate:
    """The identified values (SI, :data:`.model.PARAMETERS` order), their 95 % confidence
    half-widths, and the fit's quality."""

    values: np.ndarray
    half_width: np.ndarray
    start: np.ndarray           # the input rig's values
    chi2_reduced: float         # residual sum of squares per degree of freedom
    fit_error: float            # rms of |measured − model| / |measured| over the outputs
    bins: int
    periods: int

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {p.name: {'value': float(v), 'ci95': float(h), 'unit': p.unit,
                         'input': float(s), 'change': float(v / s - 1.0)}
                for p, v, h, s in zip(PARAMETERS, self.values, self.half_width, self.start)}


def _model(rig: Rig, x: np.ndarray, sp: Spectra, period: float) -> np.ndarray:
    values = values_of(rig) * np.exp(x)
    G = response(rig_with(rig, values), sp.freq_hz, period, rig.sensors.position_gain)
    return np.einsum('mij,mj->mi', G, sp.inputs)


def fit(rig: Rig, sp: Spectra, period: float) -> Estimate:
    """The values of :data:`.model.PARAMETERS` that make the sampled model of
    ``rig`` (its other values kept) reproduce ``sp``."""
    from scipy.optimize import least_squares
    w = 1.0 / np.sqrt(sp.variance)

    def residual(x: np.ndarray) -> np.ndarray:
        e = (sp.outputs - _model(rig, x, sp, period)) * w
        return np.concatenate([e.real.ravel(), e.imag.ravel()])
    n_res = 2 * sp.outputs.size
    if n_res <= 2 * len(NAMES):
        raise IdentifyError(f'{sp.outputs.shape[0]} excited frequencies: too few for '
                            f'{len(NAMES)} parameters')
    try:
        sol = least_squares(residual, np.zeros(len(NAMES)), x_scale=0.1, method='trf',
                            bounds=(np.full(len(NAMES), -1.6), np.full(len(NAMES), 1.6)))
    except ValueError as exc:          # a rig the values make invalid
        raise IdentifyError(f'the fit left the valid rigs: {exc}') from None
    dof = n_res - len(NAMES)
    chi2 = float(2 * sol.cost / dof)
    J = sol.jac
    try:
        cov = np.linalg.inv(J.T @ J) * max(1.0, chi2)
    except np.linalg.LinAlgError:
        cov = np.full((len(NAMES), len(NAMES)), np.inf)
    sx = np.sqrt(np.maximum(np.diag(cov), 0.0))
    start = values_of(rig)
    values = start * np.exp(sol.x)
    model = _model(rig, sol.x, sp, period)
    rel = np.abs(sp.outputs - model) / np.maximum(np.abs(sp.outputs), 1e-300)
    return Estimate(values, np.abs(values) * (np.exp(1.96 * sx) - 1.0), start, chi2,
                    float(np.sqrt(np.mean(rel ** 2))), sp.outputs.shape[0], sp.periods)
