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

import numpy as np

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


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .bounds import estimate_bounds
    from .controllers.vss import VSSController
    from .simulate import simulate
    from .trajectory import CartesianLine

    robot = _load(args)
    unc = _uncertainty(args)
    traj = CartesianLine.default_for(robot, length=args.length, duration=args.duration)
    ref = traj.sample_many(np.linspace(0.0, traj.duration, 200))
    v_max = 1.5 * np.abs(ref.v).max(axis=0) + 0.1
    u_max = 2.0 * np.abs(ref.a).max(axis=0) + args.eta + 1.0
    bounds = estimate_bounds(robot, unc, v_max=v_max, u_max=u_max, seed=args.seed)
    nominal = unc.nominal(robot)
    controller = VSSController(
        nominal, bounds, design=args.design, smoothing=args.smoothing, lam=args.lam,
        eta=args.eta, dt=args.dt, delta=args.delta, phi=args.phi,
    )  # fmt: skip
    payload = unc.payload_nominal if args.payload_true is None else args.payload_true
    plant = unc.plant(robot, payload=payload, link_scale=args.link_scale)
    result = simulate(
        plant, controller, traj, dt=args.dt, duration=traj.duration + args.settle,
        encoder_counts=args.encoder_counts, velocity_noise=args.velocity_noise,
        delay_steps=args.delay_steps, seed=args.seed,
    )  # fmt: skip
    print(result.summary())
    if args.out:
        print(f"wrote {result.save(args.out)}")
    if args.html:
        print(f"wrote {result.to_html(args.html, robot=robot)}")
    if args.view:
        from .viz.meshcat import serve

        serve(robot, result.t, result.q, q_ref=result.q_ref, speed=args.speed)
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from .results import RunResult
    from .robot import load_robot
    from .viz.meshcat import serve

    result = RunResult.load(args.run)
    robot = load_robot(result.meta.get("robot_source") or result.meta["robot"])
    serve(robot, result.t, result.q, q_ref=result.q_ref, speed=args.speed, port=args.port)
    return 0


def _cmd_paper(args: argparse.Namespace) -> int:
    from .studies.paper import run_paper_study

    study = run_paper_study(args.out, quick=args.quick, progress=not args.no_progress)
    print(study.summary())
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

    p = sub.add_parser("simulate", help="simulate one VSS run along a Cartesian line")
    _add_robot_args(p, positional=False)
    _add_uncertainty_args(p)
    p.add_argument("--design", default="full", help="full, decoupled or simplified")
    p.add_argument("--smoothing", default="balance", help="sign, sat, balance or conti")
    p.add_argument("--dt", type=float, default=1e-3, help="sampling period [s]")
    p.add_argument("--lam", type=float, default=40.0, help="lambda [1/s]")
    p.add_argument("--eta", type=float, default=40.0, help="eta [rad/s^2]")
    p.add_argument("--delta", type=float, default=0.1, help="delta of conti [rad/s]")
    p.add_argument("--phi", type=float, default=0.1, help="fixed Phi of sat [rad/s]")
    p.add_argument("--payload-true", type=float, default=None, help="the plant's payload [kg]")
    p.add_argument("--link-scale", type=float, default=1.0, help="the plant's link inertia scale")
    p.add_argument("--length", type=float, default=0.3, help="length of the Cartesian line [m]")
    p.add_argument("--duration", type=float, default=2.0, help="duration of the line [s]")
    p.add_argument("--settle", type=float, default=0.5, help="time simulated after the line [s]")
    p.add_argument("--encoder-counts", type=int, default=None, help="counts per revolution")
    p.add_argument("--velocity-noise", type=float, default=0.0, help="tachometer noise [rad/s]")
    p.add_argument("--delay-steps", type=int, default=0, help="measurement delay [samples]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="write the run to this .npz file")
    p.add_argument("--html", default=None, help="write a self-contained Meshcat replay")
    p.add_argument("--view", action="store_true", help="replay the run in a live Meshcat viewer")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed factor")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("view", help="replay a saved run in a live Meshcat viewer on 127.0.0.1")
    p.add_argument("run", help="a .npz file written by `vss-pin simulate --out`")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed factor")
    p.add_argument("--port", type=int, default=None, help="port (default: a free one)")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("paper", help="reproduce the paper's Tables 1 and 3, Figs. 11-14 and claims")
    p.add_argument("--out", required=True, help="output directory (tables, figures, claims.md)")
    p.add_argument("--quick", action="store_true", help="smoke version: shorter path, fewer cases")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_paper)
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
