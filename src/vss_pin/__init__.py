"""vss_pin: robust sliding-mode (VSS) trajectory control of robot manipulators on Pinocchio.

The public API is re-exported here lazily, so ``import vss_pin`` stays cheap and
has no side effects (no server, no file written, no model loaded).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    # robots
    "Robot": "robot",
    "load_robot": "robot",
    "robot_names": "robot",
    "n_link_chain": "chains",
    # uncertainty and bounds
    "Uncertainty": "uncertainty",
    "Bounds": "bounds",
    "SimplifiedBounds": "bounds",
    "Verification": "bounds",
    "estimate_bounds": "bounds",
    "OnlineModelError": "model_error",
    # control
    "Design": "controllers.vss",
    "Smoothing": "controllers.vss",
    "VSSController": "controllers.vss",
    "ComputedTorque": "controllers.baselines",
    "PDGravity": "controllers.baselines",
    # trajectories and simulation
    "Reference": "trajectory",
    "JointQuintic": "trajectory",
    "JointViaPoints": "trajectory",
    "CartesianLine": "trajectory",
    "Hold": "trajectory",
    "simulate": "simulation",
    "RunResult": "results",
    "Metrics": "metrics",
    # sweeps
    "sweep": "studies.sweep",
    "SweepCase": "studies.cases",
    "SweepResult": "studies.sweep",
    "expand_config": "studies.cases",
    # errors
    "errors": "errors",
    "VSSError": "errors",
    "InfeasibleBoundsError": "errors",
    "DivergenceError": "errors",
    "RobotLoadError": "errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Import the public names on first use."""
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vss_pin' has no attribute {name!r}")
    module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
    value = module if name == "errors" else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__

