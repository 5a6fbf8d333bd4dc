"""Switching gains: the coupled-gain system and its decoupled forms (theory.md D1–D3, F2, F3).

All gains are accelerations [rad/s²]. ``D`` has a zero diagonal, so the
coupling sums Σ_{j≠i} D_ij x_j are the matrix product ``D @ x``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InfeasibleBoundsError


@dataclass(frozen=True)
class CoupledGains:
    """Solution of the coupled-gain system (I − C) k = k' (theory.md D2).

    Attributes:
        k: the switching gains k ≥ k' ≥ 0 [rad/s²].
        k_prime: the right-hand side k' [rad/s²].
        C: the coupling matrix C_ij = β_i D_ij |σ_j| (zero diagonal).
    """

    k: np.ndarray
    k_prime: np.ndarray
    C: np.ndarray

    @property
    def rho(self) -> float:
        """Spectral radius of C at this state."""
        return spectral_radius(self.C)


def spectral_radius(C: np.ndarray) -> float:
    """ρ(C), the largest eigenvalue modulus of a square matrix."""
    if C.shape[0] == 1:
        return float(abs(C[0, 0]))
    return float(np.max(np.abs(np.linalg.eigvals(C))))


def coupled_rhs(
    beta: np.ndarray,
    D: np.ndarray,
    u_hat: np.ndarray,
    c: np.ndarray,
    sigma: np.ndarray,
    F: np.ndarray,
    eta: np.ndarray,
) -> np.ndarray:
    """k'_i = (β_i − 1)|û_i| + β_i [F_i + Σ_{j≠i} D_ij |û_j − c_j σ_j| + η_i] (theory.md D2)."""
    return (beta - 1.0) * np.abs(u_hat) + beta * (F + D @ np.abs(u_hat - c * sigma) + eta)


def coupled_gains(
    beta: np.ndarray,
    D: np.ndarray,
    u_hat: np.ndarray,
    c: np.ndarray,
    sigma: np.ndarray,
    F: np.ndarray,
    eta: np.ndarray,
) -> CoupledGains:
    """Solve (I − C) k = k' with C_ij = β_i D_ij |σ_j| (theory.md D1, D2; paper P28–P30).

    Args:
        beta: β_i [-].
        D: D_ij = G_j Δ_ij, zero diagonal [-].
        u_hat: û [rad/s²].
        c: c_j = λ_j Φ_j / β_j − k_j^d for the balance condition, 0 otherwise [rad/s²].
        sigma: σ [-].
        F: model-error bound [rad/s²].
        eta: η [rad/s²].

    Raises:
        InfeasibleBoundsError: ρ(C) ≥ 1 at this state, so no k ≥ 0 solves D1.
    """
    k_prime = coupled_rhs(beta, D, u_hat, c, sigma, F, eta)
    C = beta[:, None] * D * np.abs(sigma)[None, :]
    k = np.linalg.solve(np.eye(len(beta)) - C, k_prime)
    if np.any(k < k_prime - 1e-9 * (1.0 + np.abs(k_prime))):
        raise InfeasibleBoundsError(
            f"coupled-gain system has no non-negative solution here: rho(C) = "
            f"{spectral_radius(C):.3g} >= 1 (theory.md D2). Remedies: {InfeasibleBoundsError.REMEDIES}.",
            rho=spectral_radius(C),
        )
    return CoupledGains(k, k_prime, C)


def decoupled_gains(beta: np.ndarray, u_hat: np.ndarray, F: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """k_i = (β_i − 1)|û_i| + β_i (F_i + η_i): D2 with C = 0 (theory.md F2; F3 with F → d)."""
    return (beta - 1.0) * np.abs(u_hat) + beta * (F + eta)


def desired_gains(
    beta: np.ndarray, a_d: np.ndarray, F_d: np.ndarray, eta: np.ndarray, D: np.ndarray | None = None
) -> np.ndarray:
    """k^d at the desired state, where û = a_d and σ = 0 (theory.md D3) [rad/s²].

    k_i^d = (β_i − 1)|a_d,i| + β_i [F_i(x_d) + Σ_{j≠i} D_ij |a_d,j| + η_i]; with
    ``D=None`` the coupling sum is dropped (decoupled and simplified designs).
    """
    coupling = 0.0 if D is None else D @ np.abs(a_d)
    return (beta - 1.0) * np.abs(a_d) + beta * (F_d + coupling + eta)
