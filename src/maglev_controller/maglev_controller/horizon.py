"""Predictive command horizon (no ROS): the commands the controller would send next if no
new measurement came, so that the plant side can ride through a stall of the computer side.

With each command (the answer to sample k) the controller also predicts the answers to
samples k+o for the offsets o of :attr:`CommandPredictor.offsets`: the closed loop of the
design model (plant, integrators, delay; :func:`~maglev_controller.design.discretize`)
under its own state feedback, started from the estimate. Two corrections make the
prediction hold under a load, which the observer cannot see:

* the load is estimated from the estimate itself (the generalised force that balances the
  measured current, the position and the estimated acceleration, low-passed) and held over
  the horizon as an input of the model;
* the observer's steady-state bias under that load (it sees the load as an unexplained
  acceleration: about 2.7 mm/s of velocity error per 100 N on the default rig) is removed
  from the start state, and the law's integrals are shifted by what they absorbed of it,
  so the corrected state gives the law's own answer (at zero power under a load: no kick).

How long a prediction holds is set by the unstable open-loop pole p (about 30 rad/s on the
default rig): the error of the start state grows like exp(p·t), ×90 in 150 ms
(docs/design.md, "Command horizon"). The points are every sample for the first
``dense`` samples, then every ``step`` samples; the plant interpolates linearly between them.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from maglev_plant.linear import PHYS, linear_model, load_map, mechanics
from maglev_plant.rig import Rig

from . import kernel
from .gains import Gains
from .law import ZeroPowerLaw

DEFAULT_SAMPLES = 300      # 300 ms at 1 kHz (docs/design.md, "Command horizon": "The length H")
POINT_STEP = 10            # samples between the points after the first ``dense`` ones
LOAD_TIME_CONSTANT = 0.02  # s, low-pass of the load estimate


def horizon_offsets(samples: int, dense: int = 10, step: int = POINT_STEP) -> np.ndarray:
    """Sample offsets of the horizon's points: 1..dense, then every ``step``, ending at
    ``samples`` exactly (empty for 0)."""
    if samples <= 0:
        return np.zeros(0, dtype=np.int64)
    head = list(range(1, min(dense, samples) + 1))
    tail = list(range(head[-1] + step, samples, step))
    pts = head + tail + ([samples] if samples > head[-1] else [])
    return np.array(sorted(set(pts)), dtype=np.int64)


class CommandPredictor:
    """Predicts the next commands of a :class:`~.law.ZeroPowerLaw` (see module doc).

    Parameters
    ----------
    rig : Rig
        The rig the gains were designed for (its model is discretised again here).
    gains : Gains
        The controller's gains.
    samples : int
        Horizon length [samples]; 0 disables the prediction (no points).
    """

    def __init__(self, rig: Rig, gains: Gains, samples: int = DEFAULT_SAMPLES,
                 dense: int = 10, step: int = POINT_STEP) -> None:
        from .design import discretize
        T = gains.period
        lin = linear_model(rig)
        dm = discretize(lin, T)
        self.offsets = horizon_offsets(samples, dense, step)
        self.samples = int(samples)
        self._Phi, self._Gam = dm.Phi.copy(), dm.Gam.copy()
        p = list(PHYS)
        blk = np.zeros((8, 8))
        blk[:6, :6], blk[:6, 6:] = lin.A[np.ix_(p, p)], lin.E[p, :]
        self._Gw = np.zeros((10, 2))
        self._Gw[p, :] = scipy.linalg.expm(blk * T)[:6, 6:]
        mech = [2, 3, 6, 7]
        blk = np.zeros((6, 6))
        blk[:4, :4], blk[:4, 4:] = lin.A[np.ix_(mech, mech)], lin.E[mech, :]
        gw_m = scipy.linalg.expm(blk * T)[:4, 4:]
        ilc = np.eye(4) - gains.L @ gains.C
        self._bias = np.linalg.solve(np.eye(4) - ilc @ gains.Phi, ilc @ gw_m)
        # the law's integrals absorbed the bias: K·[z; d] = K·[z + e; d] − K_q·shift
        K = gains.K
        self._qshift = np.linalg.solve(K[:, 4:6], K[:, [2, 3, 6, 7]] @ self._bias)
        M, K_net, C_pm = mechanics(rig)
        back = np.linalg.inv(load_map(rig))      # generalised force -> [F_y, M_z]
        self._W = np.hstack([back @ (-rig.k_i * np.eye(2)), back @ (M / T + C_pm),
                             back @ (-M / T), back @ K_net])
        self._alpha = T / LOAD_TIME_CONSTANT
        self._T = T
        self.reset()
        law = ZeroPowerLaw(gains)
        self.observe(np.zeros(8))
        self.predict(np.zeros(8), np.zeros(2), law)   # compile (or load the cache) now
        self.reset()

    def reset(self) -> None:
        self.hs = np.zeros(kernel.N_HS)

    @property
    def load(self) -> np.ndarray:
        """The load estimate [F_y N, M_z N*m] the prediction holds."""
        return self.hs[kernel.HS_LOAD].copy()

    def observe(self, z_hat: np.ndarray) -> None:
        """Update the load estimate with the estimate of this sample (every sample)."""
        kernel.load_estimate(self.hs, np.asarray(z_hat, dtype=float), self._W, self._T,
                             self._alpha)

    def predict(self, z_hat: np.ndarray, applied: np.ndarray, law: ZeroPowerLaw,
                measured: np.ndarray | None = None) -> np.ndarray:
        """Commands [V] (len(offsets), 2) answering samples k+offsets, for the estimate
        ``z_hat`` of sample k and the command ``applied`` during it (``law.d`` before
        ``law.update(z_hat)``); reads the law's integral offset and safe state.
        ``measured`` (len(offsets), 4), if given, is filled with the measurements the
        prediction expects at those samples, ``[Δi_a, Δi_b, y_a, y_b]`` [A, m] (the
        states the commands answer; NaN in the safe state)."""
        out = np.empty((len(self.offsets), 2))
        meas = np.empty((len(self.offsets), 4)) if measured is None else measured
        if len(self.offsets):
            kernel.horizon_predict(self.hs, np.asarray(z_hat, dtype=float),
                                   np.asarray(applied, dtype=float), law.ls,
                                   law.gain_matrix, self._Phi, self._Gam, self._Gw,
                                   self._bias, self._qshift, law.limit, self.offsets, out,
                                   meas)
        return out
