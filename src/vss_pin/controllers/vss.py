"""The VSS controller: full, decoupled and simplified designs (theory.md B, D, E, F).

One class covers the three designs of theory.md F and the four smoothing laws
of E. Per step it computes, in order:

1. e = q ⊖ q_d, ė = v − v_d, the integral z, s (B1, B2) and û (B3);
2. the gains: k^d at the desired state (D3), σ (E), then k from the coupled
   system (D2, FULL), or per joint (F2 DECOUPLED, F3 SIMPLIFIED);
3. k̄ (D5 for BALANCE, k̄ = k otherwise) and the torque
   τ = M̂ G(û − k̄σ) + ĥ (B4), or τ_i = m̂_i(û_i − k̄_iσ_i) + ĝ_i + f̂_v,i v_i (F3);
4. Φ for the next step by the exact update of D6 (BALANCE).

All arrays are allocated once in the constructor; the hot path builds no
Python objects beyond what the Pinocchio bindings return.
"""

from __future__ import annotations

import warnings
from enum import Enum

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from ..bounds import Bounds
from ..errors import DiscreteStabilityWarning, InputError, UnknownNameError, as_joint_vector
from ..gains import desired_gains
from ..model_error import OnlineModelError
from ..robot import Robot
from ..sliding import Smoothing, initial_integral
from ..trajectory import Reference
from .base import Controller, Telemetry, check_dt

__all__ = ["Design", "Smoothing", "VSSController"]

#: Default floor Φ_min of the balance condition [rad/s] (theory.md D6).
DEFAULT_PHI_MIN = 1e-3


class Design(str, Enum):
    """The three designs of theory.md F."""

    FULL = "full"  #: F1: complete nominal model, coupled gains (D2) solved every step.
    DECOUPLED = "decoupled"  #: F2: complete nominal model, per-joint gains (C = 0).
    SIMPLIFIED = "simplified"  #: F3: one one-link design per joint, online gravity only.

    @classmethod
    def parse(cls, value: str | Design) -> Design:
        """Turn a string (CLI, TOML) into a Design, listing the valid values on error."""
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            raise UnknownNameError("design", str(value), [m.value for m in cls]) from None


class VSSController(Controller):
    """Sliding-mode trajectory controller with a boundary layer (theory.md B4, D, E, F).

    Args:
        nominal_robot: the model the controller believes (``Uncertainty.nominal(robot)``).
        bounds: the bounds for this robot and Θ (:func:`vss_pin.estimate_bounds`).
        design: ``Design.FULL``, ``DECOUPLED`` or ``SIMPLIFIED`` (or its string).
        smoothing: ``Smoothing.SIGN``, ``SAT``, ``BALANCE`` or ``CONTI`` (or its string).
        lam: λ per joint [1/s], scalar or vector (D7: λ ≤ ν_s / 5).
        eta: η per joint [rad/s²], the reaching rate (D1).
        dt: sampling period T [s].
        delta: δ of the continuous function (CONTI) [rad/s].
        phi: constant layer thickness Φ of SAT [rad/s].
        phi_min: floor Φ_min of the balance condition [rad/s] (D6).
        online_F: an :class:`~vss_pin.model_error.OnlineModelError` to evaluate
            F(q, v) at every step (FULL and DECOUPLED), instead of the constant
            ``bounds.F`` (C3).

    Raises:
        InfeasibleBoundsError: ``design`` is FULL and ``bounds.rho ≥ 1`` (D2).
        InputError: λ ≤ 0, η < 0, δ ≤ 0, Φ ≤ 0, dt ≤ 0, or wrong vector sizes.
    """

    def __init__(
        self,
        nominal_robot: Robot,
        bounds: Bounds,
        *,
        design: Design | str = Design.FULL,
        smoothing: Smoothing | str = Smoothing.BALANCE,
        lam: float | np.ndarray = 40.0,
        eta: float | np.ndarray = 40.0,
        dt: float = 1e-3,
        delta: float | np.ndarray = 0.1,
        phi: float | np.ndarray = 0.1,
        phi_min: float | np.ndarray = DEFAULT_PHI_MIN,
        online_F: OnlineModelError | None = None,
    ) -> None:
        self.robot = nominal_robot
        self.design = Design.parse(design)
        self.smoothing = Smoothing.parse(smoothing)
        self.dt = check_dt(dt)
        n = nominal_robot.nv
        if bounds.n != n or tuple(bounds.joint_names) != tuple(nominal_robot.joint_names):
            raise InputError(
                f"bounds were computed for {bounds.robot_name!r} with {bounds.n} joints; "
                f"the nominal robot {nominal_robot.name!r} has {n}. Estimate bounds for this robot."
            )
        self.bounds = bounds
        self.lam = _positive(lam, n, "lam", "1/s")
        self.eta = _nonnegative(eta, n, "eta", "rad/s^2")
        self.delta = _positive(delta, n, "delta", "rad/s")
        self.phi_fixed = _positive(phi, n, "phi", "rad/s")
        self.phi_min = _positive(phi_min, n, "phi_min", "rad/s")
        if online_F is not None and self.design is Design.SIMPLIFIED:
            raise InputError(
                "online_F applies to the FULL and DECOUPLED designs; the simplified design "
                "uses the lumped disturbance bound bounds.simplified.d (theory.md F3)"
            )
        self.online_F = online_F
        if self.design is Design.FULL:
            bounds.require_full()

        if self.design is Design.SIMPLIFIED:
            sb = bounds.simplified
            self.beta = np.array(sb.beta)
            self._gain_scale = np.array(sb.m_hat)  # τ_i = m̂_i u_i + ...
            self._F = np.array(sb.d)
        else:
            self.beta = np.array(bounds.beta)
            self._gain_scale = np.array(bounds.G)  # u_i = G_i (û_i − k̄_i σ_i)
            self._F = np.array(bounds.F)
        self._D = np.array(bounds.D)
        self._bD = self.beta[:, None] * self._D  # β_i D_ij, for C = βD|σ|
        self._eye = np.eye(n)
        self._lam2 = self.lam**2
        self._two_lam = 2.0 * self.lam
        self._lam_over_beta = self.lam / self.beta
        self._beta_m1 = self.beta - 1.0

        model = nominal_robot.model
        self._model = model
        self._data = model.createData()
        self._damping = np.array(model.damping)
        self.telemetry = Telemetry(n)
        if self.design is Design.FULL:
            self.telemetry.C = np.zeros((n, n))
        self._z = np.zeros(n)
        self._e_prev = np.zeros(n)
        self._u = np.zeros(n)
        self._star = np.zeros(n)
        self._I_minus_C = np.zeros((n, n), order="F")
        self._half_dt = 0.5 * self.dt
        self._beta_F_eta = self.beta * (self._F + self.eta)
        self._beta_over_lam = self.beta / self.lam
        self._decay_up = np.exp(-self.lam * self.dt)  # D6, Φ ≤ Φ*
        self._decay_down = np.exp(-self.lam * self.dt / self.beta**2)  # D6, Φ > Φ*
        self._shape_q = (nominal_robot.nq,)
        self._shape_v = (n,)
        self._phi = np.array(self.phi_fixed)
        self._started = False
        self._warned = False
        self._check_discrete_condition_static()

    # ---------------------------------------------------------------- interface
    @property
    def label(self) -> str:
        """A short name for tables and legends."""
        return f"{self.design.value}/{self.smoothing.value}"

    def describe(self) -> dict:
        """A JSON-serialisable description of the controller."""
        return {
            "controller": "VSSController",
            "design": self.design.value,
            "smoothing": self.smoothing.value,
            "dt": self.dt,
            "lam": self.lam.tolist(),
            "eta": self.eta.tolist(),
            "delta": self.delta.tolist(),
            "phi": self.phi_fixed.tolist(),
            "phi_min": self.phi_min.tolist(),
            "beta": self.beta.tolist(),
            "rho": float(self.bounds.rho),
            "online_F": None if self.online_F is None else self.online_F.n_scenarios,
        }

    def reset(self, q0: np.ndarray, v0: np.ndarray, t0: float = 0.0, ref: Reference | None = None) -> None:
        """Reset z, Φ and the telemetry (theory.md B2, D4).

        z(0) and Φ(0) need the reference at t0: pass ``ref``, or they are set
        on the first :meth:`compute` from its state and reference, so that
        s(0) = 0 and Φ(0) = β k^d(0) / λ.
        """
        self._started = False
        self._warned = False
        self._phi[:] = self.phi_fixed
        self._z[:] = 0.0
        self.telemetry.t = float(t0)
        if ref is not None:
            q0 = np.asarray(q0, dtype=float)
            v0 = np.asarray(v0, dtype=float)
            self._check_state(q0, v0, ref)
            self._start(q0, v0, ref)

    def _start(self, q: np.ndarray, v: np.ndarray, ref: Reference) -> None:
        e = pin.difference(self._model, ref.q, q)
        e_dot = v - ref.v
        self._z[:] = initial_integral(e, e_dot, self.lam)
        self._e_prev[:] = e
        if self.smoothing is Smoothing.BALANCE:
            k_d = self._desired_gain(ref, self._F_at(ref.q, ref.v))
            self._phi[:] = np.maximum(self.beta * k_d / self.lam, self.phi_min)
        self._started = True

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: Reference) -> np.ndarray:
        """One control step (theory.md B–F); returns τ [N·m] to hold for dt.

        The torque of B4, M̂(q)u + ĥ(q, v), is one ``pin.rnea(q, v, u)`` call
        (armature included) plus F̂_v v: the gains need no M̂, only the bounds.
        """
        if q.shape != self._shape_q or v.shape != self._shape_v or ref.q.shape != self._shape_q:
            self._check_state(q, v, ref)
        tel = self.telemetry
        if not self._started:
            self._check_state(q, v, ref)
            self._start(q, v, ref)
            e = self._e_prev
        else:
            e = pin.difference(self._model, ref.q, q)
            self._z += self._half_dt * (e + self._e_prev)  # trapezoidal ∫e dt (B2)
            self._e_prev[:] = e
        tel.e[:] = e
        e_dot = np.subtract(v, ref.v, out=tel.e_dot)
        # B2: s = ė + 2λe + λ²z;  B3: û = a_d − 2λė − λ²e
        s = tel.s
        np.multiply(self._lam2, self._z, out=s)
        s += self._two_lam * e
        s += e_dot
        u_hat = tel.u_hat
        np.multiply(self._lam2, e, out=u_hat)
        u_hat += self._two_lam * e_dot
        np.subtract(ref.a, u_hat, out=u_hat)

        design = self.design
        if self.online_F is None:
            base = self._beta_F_eta  # β(F + η), constant
        else:
            h_hat = pin.nonLinearEffects(self._model, self._data, q, v) + self._damping * v
            base = self.beta * (self.online_F(q, v, h_hat) + self.eta)

        # D3: k^d at the desired state (û = a_d, σ = 0)
        k_d = tel.k_d
        abs_a = np.abs(ref.a)
        np.multiply(self._beta_m1, abs_a, out=k_d)
        k_d += base
        if design is Design.FULL:
            k_d += self._bD @ abs_a

        # E: σ
        phi = self._phi
        sigma = tel.sigma
        law = self.smoothing
        if law is Smoothing.SIGN:
            np.sign(s, out=sigma)
        elif law is Smoothing.CONTI:
            np.abs(s, out=sigma)
            sigma += self.delta
            np.divide(s, sigma, out=sigma)
        else:
            np.divide(s, phi, out=sigma)
            np.minimum(sigma, 1.0, out=sigma)
            np.maximum(sigma, -1.0, out=sigma)

        # D1, D2 (FULL) / F2 (DECOUPLED) / F3 (SIMPLIFIED)
        k = tel.k
        abs_u = np.abs(u_hat)
        np.multiply(self._beta_m1, abs_u, out=k)
        k += base
        balance = law is Smoothing.BALANCE
        if design is Design.FULL:
            if balance:
                c = self._lam_over_beta * phi - k_d
                w = np.abs(u_hat - c * sigma)
            else:
                w = abs_u
            k += self._bD @ w  # k'
            C = tel.C
            np.multiply(self._bD, np.abs(sigma), out=C)
            np.subtract(self._eye, C, out=self._I_minus_C)
            _, _, sol, _info = _dgesv(self._I_minus_C, k, overwrite_a=1, overwrite_b=1)
            k[:] = sol

        # D5: k̄
        k_bar = tel.k_bar
        if balance:
            np.multiply(self._lam_over_beta, phi, out=k_bar)
            k_bar += k
            k_bar -= k_d
            np.maximum(k_bar, 0.0, out=k_bar)
        else:
            k_bar[:] = k

        # B4 / F3
        u = np.multiply(k_bar, sigma, out=self._u)
        np.subtract(u_hat, u, out=u)
        tau = tel.tau
        if design is Design.SIMPLIFIED:
            u *= self._gain_scale  # m̂_i u_i
            g = pin.computeGeneralizedGravity(self._model, self._data, q)
            np.add(u, g, out=tau)
        else:
            u *= self._gain_scale  # G_i (û_i − k̄_i σ_i)
            tau[:] = pin.rnea(self._model, self._data, q, v, u)
        tau += self._damping * v

        tel.t = t
        if balance:
            tel.phi[:] = phi
            if not self._warned:
                self._check_discrete_condition(k_bar, phi)
            # D6: exact update with k^d held; decay e^{-λT} below Φ*, e^{-λT/β²} above
            star = np.multiply(self._beta_over_lam, k_d, out=self._star)
            decay = np.where(phi <= star, self._decay_up, self._decay_down)
            phi -= star
            phi *= decay
            phi += star
            np.maximum(phi, self.phi_min, out=phi)
        elif law is Smoothing.SAT:
            tel.phi[:] = phi
        return tau

    # ------------------------------------------------------------ internals
    def _F_at(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self.online_F is None or self.design is Design.SIMPLIFIED:
            return self._F
        return self.online_F(q, v)

    def _desired_gain(self, ref: Reference, F: np.ndarray) -> np.ndarray:
        """k^d of D3; with online F the current state's F stands for F(x_d) (an O(ε) change)."""
        D = self._D if self.design is Design.FULL else None
        return desired_gains(self.beta, ref.a, F, self.eta, D)

    def _check_discrete_condition(self, k_bar: np.ndarray, phi: np.ndarray) -> None:
        ratio = self.beta * k_bar * self.dt / phi
        if np.any(ratio >= 2.0):
            i = int(np.argmax(ratio))
            self._warned = True
            warnings.warn(
                f"discrete-time condition beta k_bar T / Phi < 2 (theory.md D6) violated on joint {i} "
                f"({self.robot.joint_names[i]!r}): {ratio[i]:.3g} at T = {self.dt * 1e3:.3g} ms. "
                "Reduce dt, reduce eta or lam, or raise phi_min.",
                DiscreteStabilityWarning,
                stacklevel=3,
            )

    def _check_discrete_condition_static(self) -> None:
        """At x = x_d, β k̄/Φ = λ (G4), so λT < 2 is necessary for the balance condition."""
        if self.smoothing is Smoothing.BALANCE and np.any(self.lam * self.dt >= 2.0):
            i = int(np.argmax(self.lam))
            warnings.warn(
                f"lam T = {self.lam[i] * self.dt:.3g} >= 2 on joint {i}: the balance condition's "
                "layer dynamics beta k_bar / Phi = lam (theory.md G4) are unstable at this sampling "
                "period (D6). Use lam <= 1 / (5 T) (D7).",
                DiscreteStabilityWarning,
                stacklevel=3,
            )
        if self.smoothing is Smoothing.SAT:
            ratio = self.beta * self.eta * self.dt / self.phi_fixed
            if np.any(ratio >= 2.0):
                i = int(np.argmax(ratio))
                warnings.warn(
                    f"beta eta T / Phi = {ratio[i]:.3g} >= 2 on joint {i} (theory.md D6): the fixed "
                    "layer is too thin for this sampling period. Raise phi or reduce dt.",
                    DiscreteStabilityWarning,
                    stacklevel=3,
                )


def _positive(value, n: int, name: str, unit: str) -> np.ndarray:
    arr = as_joint_vector(value, n, name, unit=unit)
    if np.any(arr <= 0):
        raise InputError(f"`{name}` must be > 0 [{unit}], got {arr}")
    return arr


def _nonnegative(value, n: int, name: str, unit: str) -> np.ndarray:
    arr = as_joint_vector(value, n, name, unit=unit)
    if np.any(arr < 0):
        raise InputError(f"`{name}` must be >= 0 [{unit}], got {arr}")
    return arr
