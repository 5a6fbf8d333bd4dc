"""vss_pin: robust sliding-mode (VSS) trajectory control of robot manipulators on Pinocchio.

The public API is re-exported here lazily, so ``import vss_pin`` stays cheap and
has no side effects (no server, no file written, no model loaded).
"""

from __future__ import annotations

import importlib
import sys
import types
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
    "simulate": "simulate",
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


class _Package(types.ModuleType):
    """The package's module type: an exported function keeps its name when its submodule loads.

    ``simulate`` is both a public function and the submodule ``vss_pin.simulate``.
    The first import of that submodule (``from .simulate import simulate`` inside
    the package, e.g. by ``vss_pin.studies``) makes Python bind ``vss_pin.simulate``
    to the *module*, so ``vss_pin.simulate(...)`` and ``from vss_pin import simulate``
    then gave the module, depending on import order. Bind the function instead.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == name:
            value = getattr(value, name, value)  # `errors` has no `errors`: stays the module
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
