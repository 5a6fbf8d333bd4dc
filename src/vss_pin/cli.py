"""The ``vss-pin`` command line.

Each subcommand parses its arguments into the library's own types and calls
the library; a :class:`~vss_pin.errors.VSSError` becomes a one-line message and
exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

from .errors import ConfigError, VSSError


def _payload_range(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"payload range must be MIN:MAX in kg, e.g. 0:3, got {text!r}"
        ) from exc
    return lo, hi


def _add_robot_args(p: argparse.ArgumentParser, positional: bool = True) -> None:
    if positional:
        p.add_argument("robot", help="robot name (two_link, ur5, panda, talos_arm, ...) or URDF path")
    else:
        p.add_argument("--robot", required=True, help="robot name or URDF path")
    p.add_argument("--ee-frame", default=None, help="end-effector frame (default: last frame)")
    p.add_argument("--lock", default="", help="comma-separated joints to lock (e.g. Panda's fingers)")
    p.add_argument("--armature", type=float, default=None, help="reflected rotor inertia per joint [kg m^2]")
    p.add_argument("--damping", type=float, default=None, help="viscous friction per joint [N m s/rad]")


def _add_uncertainty_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--inertia", type=float, default=0.2, help="link inertia scale rho_I (default 0.2)")
    p.add_argument("--payload", type=_payload_range, default=(0.0, 3.0), help="payload MIN:MAX [kg]")
    p.add_argument("--payload-nominal", type=float, default=1.5, help="nominal payload [kg]")
    p.add_argument("--friction", type=float, default=0.0, help="viscous friction scale rho_F")
    p.add_argument("--armature-scale", type=float, default=0.0, help="rotor inertia scale rho_J")


def default_locked_joints(name: str) -> tuple[str, ...]:
    """Joints locked by default for a named robot (Panda's fingers)."""
    return ("panda_finger_joint1", "panda_finger_joint2") if name == "panda" else ()


def _load(args: argparse.Namespace):
    from .robot import load_robot

    locked = tuple(j for j in args.lock.split(",") if j) or default_locked_joints(args.robot)
    return load_robot(
        args.robot,
        ee_frame=args.ee_frame,
        locked_joints=locked,
        armature=args.armature,
        damping=args.damping,
    )


def _uncertainty(args: argparse.Namespace):
    from .uncertainty import Uncertainty

    return Uncertainty(
        inertia=args.inertia,
        armature=args.armature_scale,
        payload=args.payload,
        payload_nominal=args.payload_nominal,
        friction=args.friction,
    )


def _cmd_bounds(args: argparse.Namespace) -> int:
    from .bounds import estimate_bounds

    robot = _load(args)
    unc = _uncertainty(args)
    b = estimate_bounds(
        robot,
        unc,
        n_configurations=args.configurations,
        n_plants=args.plants,
        v_max=args.v_max,
        margin=args.margin,
        seed=args.seed,
    )
    print(f"{robot!r} under {unc}")
    print(b.table())
    if args.verify > 0:
        print(b.verify(robot, unc, n=args.verify))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vss-pin``."""
    parser = argparse.ArgumentParser(
        prog="vss-pin",
        description="Robust sliding-mode (VSS) control with the balance condition, on Pinocchio.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("bounds", help="estimate and verify the bounds G, beta, Delta, F, rho")
    _add_robot_args(p)
    _add_uncertainty_args(p)
    p.add_argument("--configurations", type=int, default=300, help="sampled configurations")
    p.add_argument("--plants", type=int, default=40, help="random interior plants")
    p.add_argument("--v-max", type=float, default=1.0, help="velocity range [rad/s]")
    p.add_argument("--margin", type=float, default=1.1, help="safety margin mu >= 1")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--verify", type=int, default=200, help="fresh configurations to verify on (0: skip)")
    p.set_defaults(func=_cmd_bounds)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``vss-pin``; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            return int(args.func(args) or 0)
    except (VSSError, ConfigError) as exc:
        print(f"vss-pin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vss-pin {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
