"""Online model-error bound F(q, v) over a finite scenario set (theory.md C3).

F_i(q, v) = μ · max over scenarios θ of Σ_j |(M_θ⁻¹)_ij| |h_θ,j − ĥ_j|,
evaluated at the current state: K crba + K nle evaluations per step (plus
one nominal nle, which the full design computes anyway). It is more accurate
than the constant F of :func:`vss_pin.estimate_bounds`, at a cost that grows
with K.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .errors import InputError
from .robot import Robot
from .uncertainty import PlantParams, Uncertainty

#: Default number of scenarios K.
DEFAULT_SCENARIOS = 8


class OnlineModelError:
    """Evaluate F(q, v) at the current state over K plants of Θ.

    Args:
        robot: the payload-free robot.
        uncertainty: the set Θ.
        scenarios: the plants' parameters (default: the first ``k`` vertices of
            Θ, which include the two uniform-link vertices).
        k: number of scenarios when ``scenarios`` is not given.
        margin: safety margin μ ≥ 1.
    """

    def __init__(
        self,
        robot: Robot,
        uncertainty: Uncertainty,
        *,
        scenarios: Sequence[PlantParams] | None = None,
        k: int = DEFAULT_SCENARIOS,
        margin: float = 1.1,
    ) -> None:
        if scenarios is None:
            if k <= 0:
                raise InputError(f"`k` (number of scenarios) must be > 0, got {k}")
            scenarios = uncertainty.vertex_params(robot, limit=max(k, 2))[:k]
        if len(scenarios) == 0:
            raise InputError("OnlineModelError needs at least one scenario")
        if margin < 1:
            raise InputError(f"`margin` must be >= 1, got {margin}")
        self.margin = float(margin)
        self.nominal = uncertainty.nominal(robot)
        self._nom_data = self.nominal.model.createData()
        self._plants = [uncertainty.plant_from(robot, p) for p in scenarios]
        self._models = [p.model for p in self._plants]
        self._datas = [m.createData() for m in self._models]
        self._damp = [np.array(m.damping) for m in self._models]
        n = robot.nv
        self._Minv = np.empty((len(self._plants), n, n))
        self._dh = np.empty((len(self._plants), n))
        self.n_scenarios = len(self._plants)
        self._iu = np.triu_indices(n, 1)

    def __call__(self, q: np.ndarray, v: np.ndarray, h_hat: np.ndarray | None = None) -> np.ndarray:
        """F(q, v) [rad/s²]; pass ĥ(q, v) [N·m] when it is already known."""
        if h_hat is None:
            h_hat = self.nominal.nonlinear_torques(q, v, self._nom_data)
        iu = self._iu
        for i, (m, d, damp) in enumerate(zip(self._models, self._datas, self._damp, strict=True)):
            self._Minv[i] = pin.computeMinverse(m, d, q)
            self._Minv[i].T[iu] = self._Minv[i][iu]  # computeMinverse fills the upper triangle
            self._dh[i] = pin.nonLinearEffects(m, d, q, v) + damp * v
        self._dh -= h_hat
        F = np.einsum("kij,kj->ki", np.abs(self._Minv), np.abs(self._dh)).max(axis=0)
        F *= self.margin
        return F
