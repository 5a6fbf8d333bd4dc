"""Baseline controllers for comparison (theory.md F4).

- :class:`ComputedTorque`: τ = M̂(a_d − K_d ė − K_p e) + ĥ;
- :class:`PDGravity`: τ = −K_p e − K_d ė + ĝ(q).

They implement the same interface as :class:`~vss_pin.VSSController`, so every
study can compare against what users would otherwise pick. Their telemetry
fills e, ė, û and τ; s, Φ and the gains are NaN.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import InputError, as_joint_vector
from ..robot import Robot
from ..trajectory import Reference
from .base import Controller, Telemetry, check_dt


def _gains(kp, kd, n: int) -> tuple[np.ndarray, np.ndarray]:
    kp = as_joint_vector(kp, n, "kp")
    kd = as_joint_vector(kd, n, "kd")
    if np.any(kp < 0) or np.any(kd < 0):
        raise InputError(f"`kp` and `kd` must be >= 0, got kp={kp}, kd={kd}")
    return kp, kd


class ComputedTorque(Controller):
    """Computed torque on the nominal model: τ = M̂(a_d − K_d ė − K_p e) + ĥ (F4).

    Args:
        nominal_robot: the model the controller believes.
        kp: K_p [1/s²], scalar or per joint (bandwidth comparable to a VSS design
            with λ: K_p = λ²).
        kd: K_d [1/s] (K_d = 2λ).
        dt: sampling period T [s].
    """

    def __init__(
        self, nominal_robot: Robot, kp: float | np.ndarray, kd: float | np.ndarray, *, dt: float = 1e-3
    ):
        self.robot = nominal_robot
        self.dt = check_dt(dt)
        self.kp, self.kd = _gains(kp, kd, nominal_robot.nv)
        self._model = nominal_robot.model
        self._data = self._model.createData()
        self._damping = np.array(self._model.damping)
        self._iu = np.triu_indices(nominal_robot.nv, 1)
        self.telemetry = Telemetry(nominal_robot.nv)

    @classmethod
    def matching(cls, nominal_robot: Robot, lam: float | np.ndarray, *, dt: float = 1e-3) -> ComputedTorque:
        """The computed-torque controller with the bandwidth of a VSS design: K_p = λ², K_d = 2λ."""
        lam = as_joint_vector(lam, nominal_robot.nv, "lam")
        return cls(nominal_robot, lam**2, 2 * lam, dt=dt)

    def describe(self) -> dict:
        """A JSON-serialisable description of the controller."""
        return {"controller": "ComputedTorque", "dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist()}

    @property
    def label(self) -> str:
        """A short name for tables and legends."""
        return "computed-torque"

    def reset(self, q0: np.ndarray, v0: np.ndarray, t0: float = 0.0, ref: Reference | None = None) -> None:
        """Nothing to reset: the law is static."""
        self.telemetry.t = float(t0)

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: Reference) -> np.ndarray:
        """τ = M̂(a_d − K_d ė − K_p e) + ĥ [N·m]."""
        self._check_state(q, v, ref)
        tel = self.telemetry
        e = pin.difference(self._model, ref.q, q)
        tel.e[:] = e
        np.subtract(v, ref.v, out=tel.e_dot)
        np.subtract(ref.a, self.kd * tel.e_dot + self.kp * e, out=tel.u_hat)
        pin.crba(self._model, self._data, q)
        M = self._data.M
        M.T[self._iu] = M[self._iu]
        h = pin.nonLinearEffects(self._model, self._data, q, v) + self._damping * v
        np.add(M @ tel.u_hat, h, out=tel.tau)
        tel.t = t
        return tel.tau


class PDGravity(Controller):
    """PD plus gravity compensation: τ = −K_p e − K_d ė + ĝ(q) (F4).

    Args:
        nominal_robot: the model the controller believes.
        kp: K_p [N·m/rad], scalar or per joint.
        kd: K_d [N·m·s/rad].
        dt: sampling period T [s].
    """

    def __init__(
        self, nominal_robot: Robot, kp: float | np.ndarray, kd: float | np.ndarray, *, dt: float = 1e-3
    ):
        self.robot = nominal_robot
        self.dt = check_dt(dt)
        self.kp, self.kd = _gains(kp, kd, nominal_robot.nv)
        self._model = nominal_robot.model
        self._data = self._model.createData()
        self.telemetry = Telemetry(nominal_robot.nv)

    @classmethod
    def matching(
        cls, nominal_robot: Robot, lam: float | np.ndarray, *, q: np.ndarray | None = None, dt: float = 1e-3
    ) -> PDGravity:
        """PD gains giving bandwidth λ on the diagonal inertia at ``q``: K_p = λ² M̂_ii, K_d = 2λ M̂_ii."""
        lam = as_joint_vector(lam, nominal_robot.nv, "lam")
        m = np.diag(nominal_robot.mass_matrix(nominal_robot.q_home if q is None else q))
        return cls(nominal_robot, lam**2 * m, 2 * lam * m, dt=dt)

    def describe(self) -> dict:
        """A JSON-serialisable description of the controller."""
        return {"controller": "PDGravity", "dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist()}

    @property
    def label(self) -> str:
        """A short name for tables and legends."""
        return "pd-gravity"

    def reset(self, q0: np.ndarray, v0: np.ndarray, t0: float = 0.0, ref: Reference | None = None) -> None:
        """Nothing to reset: the law is static."""
        self.telemetry.t = float(t0)

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: Reference) -> np.ndarray:
        """τ = −K_p e − K_d ė + ĝ(q) [N·m]."""
        self._check_state(q, v, ref)
        tel = self.telemetry
        e = pin.difference(self._model, ref.q, q)
        tel.e[:] = e
        np.subtract(v, ref.v, out=tel.e_dot)
        g = pin.computeGeneralizedGravity(self._model, self._data, q)
        np.subtract(g, self.kp * e + self.kd * tel.e_dot, out=tel.tau)
        tel.t = t
        return tel.tau
