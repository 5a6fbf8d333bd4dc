"""The Meshcat scene of one or several runs: geometry, poses, paths, camera, colours.

:func:`build_scene` validates a run, samples it on a frame grid and lays out
what :mod:`vss_pin.viz.meshcat` draws. A :class:`Scene` then emits Meshcat
commands (as lowered dictionaries, ready for msgpack): the static scene, the
``set_animation`` of the recorded page, and one batch per frame for the live
viewer. The robot's geometry is loaded once, hidden, by
``pinocchio.visualize.MeshcatVisualizer`` (meshes keep their materials), and
every drawn robot is a ``vss_clone`` of it, so a mesh is stored only once.

World coordinates are z up [m]; quaternions are stored x, y, z, w.
"""

from __future__ import annotations

import gzip
import math
import struct
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError, MissingExtraError, UnknownNameError, VSSError, VSSWarning
from ..robot import Robot

RGB = tuple[float, float, float]

_GHOST_RGB: RGB = (0.10, 0.72, 0.78)
_GHOST_OPACITY = 0.3
_REF_PATH_RGB: RGB = (0.0, 0.55, 0.62)
_ACTUAL_PATH_RGB: RGB = (0.84, 0.15, 0.16)
_NEUTRAL_RGB: RGB = (0.62, 0.63, 0.66)
#: matplotlib's tab10 without its red, for the runs of a comparison.
PALETTE: tuple[RGB, ...] = (
    (0.122, 0.467, 0.706),
    (1.000, 0.498, 0.055),
    (0.173, 0.627, 0.173),
    (0.580, 0.404, 0.741),
    (0.549, 0.337, 0.294),
    (0.890, 0.467, 0.761),
    (0.498, 0.498, 0.498),
    (0.737, 0.741, 0.133),
    (0.090, 0.745, 0.812),
)
#: Green, yellow, red: the overlay colour map (the page's colour bar matches).
_COLORMAP = np.array([[0.173, 0.627, 0.173], [0.949, 0.824, 0.106], [0.839, 0.153, 0.157]])
_BACKGROUND = ([0.99, 0.99, 0.995], [0.77, 0.80, 0.85])  # top, bottom: RGB in [0, 1]
_MAX_PATH_POINTS = 1000
_LIB = "/meshcat/_lib/visuals"
_FLOAT32_EXT = 0x17  # msgpack extension code the Meshcat viewer decodes as a Float32Array


class Overlay(Enum):
    """What colours the links of the robot.

    Attributes:
        TRACKING_ERROR: ``"error"``: |q_ref,i − q_i| of the link's joint [rad],
            from green (0) to red (``error_scale``).
        SLIDING: ``"sliding"``: |s_i| / Φ_i of the link's joint (theory.md B2),
            from green (0) to red (1: on or outside the boundary layer).
    """

    TRACKING_ERROR = "error"
    SLIDING = "sliding"

    @classmethod
    def parse(cls, value: Overlay | str | None) -> Overlay | None:
        """Turn ``None``, an :class:`Overlay`, or its value or name into an :class:`Overlay`."""
        if value is None or isinstance(value, Overlay):
            return value
        for member in cls:
            if str(value).lower() in (member.value, member.name.lower()):
                return member
        raise UnknownNameError("overlay", str(value), [m.value for m in cls])


class Layout(Enum):
    """How a comparison places its runs.

    Attributes:
        OFFSET: ``"offset"``: side by side, left to right in the legend's order.
        OVERLAY: ``"overlay"``: all on the same base, the later ones translucent.
    """

    OFFSET = "offset"
    OVERLAY = "overlay"

    @classmethod
    def parse(cls, value: Layout | str) -> Layout:
        """Turn a :class:`Layout`, or its value or name, into a :class:`Layout`."""
        if isinstance(value, Layout):
            return value
        for member in cls:
            if str(value).lower() in (member.value, member.name.lower()):
                return member
        raise UnknownNameError("layout", str(value), [m.value for m in cls])


@dataclass(frozen=True)
class _Geometry:
    """One displayed geometry object of the robot."""

    source: str  # its hidden library node
    node: str  # its node name under each robot's group
    joint: int  # parent joint (0: fixed to the base)
    scale: np.ndarray  # 4x4 diag(meshScale, 1)
    corners: np.ndarray  # (8, 3) corners of its bounding box in its own frame, scaled [m]


@dataclass
class _Actor:
    """One drawn copy of the robot: a node group, its geometries, poses and colours."""

    group: str
    geoms: list[int]  # indices into Scene.geometries
    translations: np.ndarray  # (F, len(geoms), 3) [m]
    quaternions: np.ndarray  # (F, len(geoms), 4)
    colors: list[RGB | None]  # uniform colour per geometry, or None: the model's materials
    opacity: float
    link_rgb: np.ndarray | None = None  # (F, len(geoms), 3) animated colours
    robot: bool = True  # False for a ghost


@dataclass
class _Marker:
    """A small sphere that follows a point, e.g. the end effector."""

    node: str
    positions: np.ndarray  # (F, 3) [m]
    rgb: RGB


@dataclass
class Scene:
    """Everything drawn for one or several runs, sampled on one frame grid.

    Attributes:
        title: the page title.
        t0: time of the first sample [s]; frame times count from it.
        frame_times: times of the frames, from 0 [s], shape (F,).
    """

    title: str
    t0: float
    frame_times: np.ndarray
    library: list[dict]
    geometries: list[_Geometry]
    actors: list[_Actor]
    paths: list[tuple[str, np.ndarray, RGB]]
    markers: list[_Marker]
    camera: tuple[np.ndarray, np.ndarray]  # target, position [m]
    tube_radius: float  # [m]
    legend: list[dict]
    colorbar: dict | None

    def meta(self, *, live: bool, speed: float, loop: bool, autoplay: bool) -> dict:
        """The page settings (see ``_meshcat_page.render_page``)."""
        return {
            "title": self.title,
            "live": live,
            "duration": float(self.frame_times[-1]),
            "t0": float(self.t0),
            "speed": float(speed),
            "loop": bool(loop),
            "autoplay": bool(autoplay),
            "robots": [a.group for a in self.actors if a.robot],
            "legend": self.legend,
            "colorbar": self.colorbar,
        }

    def _node(self, actor: _Actor, j: int) -> str:
        return f"/meshcat/{actor.group}/{self.geometries[actor.geoms[j]].node}"

    def static_commands(self) -> list[dict]:
        """The commands that build the scene at frame 0, in replay order."""
        mg = meshcat_modules()[1]
        top, bottom = _BACKGROUND
        target, position = self.camera
        cmds: list[dict] = [
            _prop("/Background", "top_color", list(top)),
            _prop("/Background", "bottom_color", list(bottom)),
            _prop("/Axes", "visible", False),
            {"type": "vss_camera", "position": position.tolist(), "target": target.tolist()},
            *self.library,
            _prop("/meshcat/_lib", "visible", False),
        ]
        for actor in self.actors:
            for j, g in enumerate(actor.geoms):
                color = actor.colors[j]
                cmds.append({
                    "type": "vss_clone",
                    "path": self._node(actor, j),
                    "source": self.geometries[g].source,
                    "color": list(color) if color is not None else None,
                    "opacity": float(actor.opacity),
                })
        cmds += self._robot_transforms(0)
        for name, points, rgb in self.paths:
            tube = _tube(points, self.tube_radius)
            if tube is not None:
                mesh = mg.Mesh(mg.TriangularMeshGeometry(*tube), mg.MeshPhongMaterial(color=_hex(rgb)))
                cmds.append(_set_object(f"/meshcat/paths/{name}", mesh))
        for marker in self.markers:
            sphere = mg.Mesh(mg.Sphere(2.5 * self.tube_radius), mg.MeshPhongMaterial(color=_hex(marker.rgb)))
            cmds.append(_set_object(f"/meshcat/markers/{marker.node}", sphere))
        cmds += self._marker_transforms(0)
        return cmds

    def _robot_transforms(self, k: int) -> list[dict]:
        cmds = []
        for actor in self.actors:
            for j, g in enumerate(actor.geoms):
                T = np.eye(4)
                T[:3, :3] = _rotations(actor.quaternions[k, j][None])[0]
                T[:3, 3] = actor.translations[k, j]
                cmds.append(_transform(self._node(actor, j), T @ self.geometries[g].scale))
        return cmds

    def _marker_transforms(self, k: int) -> list[dict]:
        cmds = []
        for marker in self.markers:
            T = np.eye(4)
            T[:3, 3] = marker.positions[k]
            cmds.append(_transform(f"/meshcat/markers/{marker.node}", T))
        return cmds

    def frame_command(self, k: int) -> dict:
        """One ``vss_batch`` command that moves everything to frame ``k`` (live view)."""
        cmds = self._robot_transforms(k) + self._marker_transforms(k)
        for actor in self.actors:
            if actor.link_rgb is not None:
                for j in range(len(actor.geoms)):
                    cmds.append({
                        "type": "vss_color",
                        "path": self._node(actor, j) + "/<object>",
                        "color": actor.link_rgb[k, j].tolist(),
                    })
        cmds.append({"type": "vss_time", "t": float(self.t0 + self.frame_times[k])})
        return {"type": "vss_batch", "commands": cmds}

    def animation_command(self) -> dict:
        """The ``set_animation`` command of the whole run; replay it last."""
        times = _f32(self.frame_times)
        animations = []

        def add(path: str, name: str, kind: str, values: np.ndarray) -> None:
            track = {"name": name, "type": kind, "times": times, "values": _f32(values)}
            animations.append({"path": path, "clip": {"fps": 1, "name": "default", "tracks": [track]}})

        for actor in self.actors:
            for j in range(len(actor.geoms)):
                add(self._node(actor, j), ".position", "vector3", actor.translations[:, j])
                add(self._node(actor, j), ".quaternion", "quaternion", actor.quaternions[:, j])
                if actor.link_rgb is not None:
                    add(self._node(actor, j) + "/<object>", ".material.color", "color", actor.link_rgb[:, j])
        for marker in self.markers:
            add(f"/meshcat/markers/{marker.node}", ".position", "vector3", marker.positions)
        return {
            "type": "set_animation",
            "path": "",
            "animations": animations,
            "options": {"play": False, "repetitions": 1},
        }

    def recording(self) -> bytes:
        """The gzip-compressed command stream of a recorded page, the animation last.

        Each command is a little-endian uint32 length followed by its msgpack bytes.
        """
        packed = [pack(c) for c in [*self.static_commands(), self.animation_command()]]
        stream = b"".join(struct.pack("<I", len(p)) + p for p in packed)
        return gzip.compress(stream, compresslevel=6, mtime=0)


def build_scene(
    robot: Robot,
    t: object,
    runs: dict[str, object],
    q_ref: object | None,
    *,
    fps: float,
    title: str | None,
    compare: bool = False,
    layout: Layout = Layout.OVERLAY,
    overlay: Overlay | str | None = None,
    s: object | None = None,
    phi: object | None = None,
    error_scale: float | None = None,
) -> Scene:
    """Validate a run (or, with ``compare``, several), sample it at ``fps``, lay out the scene.

    Args:
        robot: the robot.
        t: sample times (N,) [s].
        runs: label -> configurations (N, nq); exactly one unless ``compare``.
        q_ref: reference configurations (N, nq), or ``None``.
        fps: frame rate [1/s].
        title: page title, or ``None`` for the default.
        compare: draw each run in its own colour.
        layout: how a comparison places its runs.
        overlay: link colouring of a single run.
        s: sliding variables (N, nv) [rad/s], for ``Overlay.SLIDING``.
        phi: boundary layer Φ, scalar, (nv,) or (N, nv) [rad/s].
        error_scale: tracking error drawn red [rad], for ``Overlay.TRACKING_ERROR``.

    Returns:
        The scene.
    """
    if not isinstance(robot, Robot):
        raise InputError(f"`robot` must be a vss_pin.Robot, got {type(robot).__name__}")
    times = as_times(t)
    n = len(times)
    qs = {
        label: as_configurations(robot, q, n, f"runs[{label!r}]" if compare else "q")
        for label, q in runs.items()
    }
    qr = as_configurations(robot, q_ref, n, "q_ref") if q_ref is not None else None
    fps = positive(fps, "fps")
    overlay = Overlay.parse(overlay)
    idx = frame_indices(times, fps)

    gmodel = _display_geometry(robot)
    library, loaded = _library_commands(robot, gmodel)
    keep = [i for i, g in enumerate(gmodel.geometryObjects) if f"{_LIB}/{g.name}" in loaded]
    if not keep:
        raise VSSError(f"no visual geometry of robot {robot.name!r} could be displayed")
    geometries = [_describe(gmodel.geometryObjects[i], j) for j, i in enumerate(keep)]
    kin = _Kinematics(robot, gmodel, keep)
    everything = list(range(len(geometries)))
    moving = [g for g in everything if geometries[g].joint != 0]

    link_rgb, colorbar = None, None
    if overlay is not None:
        values, colorbar = _overlay_values(robot, overlay, qs[next(iter(qs))], qr, s, phi, error_scale)
        link_rgb = _link_colors(robot, geometries, values[idx])

    poses = {label: kin.poses(q[idx]) for label, q in qs.items()}
    ref_poses = kin.poses(qr[idx]) if qr is not None else None
    dense = _decimate(n, _MAX_PATH_POINTS)
    ee = {label: kin.ee_path(q[dense]) for label, q in qs.items()}
    ee_frames = {label: kin.ee_path(q[idx]) for label, q in qs.items()}
    drawn = [*poses.values(), *([ref_poses] if ref_poses is not None else [])]
    corners = _corners(geometries, drawn, everything)
    direction = _view_direction(np.concatenate([_corners(geometries, drawn, moving), *ee.values()]))

    labels = list(qs)
    offsets = [np.zeros(3) for _ in labels]
    if compare and layout is Layout.OFFSET and len(labels) > 1:
        right = _camera_basis(direction)[0]
        across = np.array([right[0], right[1], 0.0])
        across = across / np.linalg.norm(across) if np.linalg.norm(across) > 1e-9 else np.array([1.0, 0, 0])
        extent = corners @ across
        spacing = 1.1 * float(np.max(extent) - np.min(extent))
        offsets = [(i - (len(labels) - 1) / 2.0) * spacing * across for i in range(len(labels))]

    actors: list[_Actor] = []
    paths: list[tuple[str, np.ndarray, RGB]] = []
    markers: list[_Marker] = []
    legend: list[dict] = []
    points = []
    for i, (label, off) in enumerate(zip(labels, offsets, strict=True)):
        trans, quats = poses[label]
        if compare:
            rgb = PALETTE[i]
            geoms = everything if layout is Layout.OFFSET or i == 0 else moving
            colors = [_NEUTRAL_RGB if geometries[g].joint == 0 else rgb for g in geoms]
            opacity = 1.0 if layout is Layout.OFFSET or i == 0 else 0.6
            actors.append(_Actor(f"run_{i}", geoms, trans[:, geoms] + off, quats[:, geoms], colors, opacity))
            paths.append((f"run_{i}", ee[label] + off, rgb))
            markers.append(_Marker(f"ee_{i}", ee_frames[label] + off, rgb))
            legend.append({"label": label, "color": _css(rgb)})
        else:
            colors = [_NEUTRAL_RGB if link_rgb is not None else None for _ in everything]
            actors.append(_Actor("robot", everything, trans, quats, colors, 1.0, link_rgb))
            paths.append(("actual", ee[label], _ACTUAL_PATH_RGB))
            markers.append(_Marker("ee", ee_frames[label], _ACTUAL_PATH_RGB))
            legend.append({"label": "end-effector path", "color": _css(_ACTUAL_PATH_RGB)})
        points.append(ee[label] + off)
        if ref_poses is not None and (i == 0 or layout is Layout.OFFSET):
            group = f"reference/run_{i}" if compare and layout is Layout.OFFSET else "reference"
            ghost = _Actor(
                group, moving, ref_poses[0][:, moving] + off, ref_poses[1][:, moving],
                [_GHOST_RGB] * len(moving), _GHOST_OPACITY, robot=False,
            )
            actors.append(ghost)
            ee_ref = kin.ee_path(qr[dense]) + off
            paths.append((f"reference_{i}", ee_ref, _REF_PATH_RGB))
            markers.append(_Marker(f"ee_ref_{i}", kin.ee_path(qr[idx]) + off, _REF_PATH_RGB))
            points.append(ee_ref)
    if ref_poses is not None:
        legend.append({"label": "reference (ghost)", "color": _css(_GHOST_RGB), "opacity": 0.5})
        legend.append({"label": "reference path", "color": _css(_REF_PATH_RGB)})
    if compare and layout is Layout.OFFSET and len(labels) > 1:
        legend.insert(0, {"label": "left to right:", "color": "transparent"})

    cloud = np.concatenate([*(corners + off for off in offsets), *points])
    diagonal = float(np.linalg.norm(np.ptp(cloud, axis=0))) or 1.0
    return Scene(
        title=title if title is not None else f"{robot.name} — vss_pin",
        t0=float(times[0]),
        frame_times=times[idx] - times[0],
        library=library,
        geometries=geometries,
        actors=actors,
        paths=paths,
        markers=markers,
        camera=_fit_camera(cloud, direction),
        tube_radius=float(np.clip(0.003 * diagonal, 5e-4, 0.02)),
        legend=legend,
        colorbar=colorbar,
    )


# ---------------------------------------------------------------------------
# Geometry and kinematics
# ---------------------------------------------------------------------------


class _Kinematics:
    """World poses of the displayed geometries and of the end effector."""

    def __init__(self, robot: Robot, gmodel: pin.GeometryModel, keep: list[int]) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.gmodel = gmodel
        self.gdata = gmodel.createData()
        self.keep = keep

    def poses(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translations (F, G, 3) [m] and quaternions (F, G, 4) of the geometries."""
        F, G = len(qs), len(self.keep)
        trans = np.empty((F, G, 3))
        quats = np.empty((F, G, 4))
        for k, q in enumerate(qs):
            pin.forwardKinematics(self.model, self.data, q)
            pin.updateGeometryPlacements(self.model, self.data, self.gmodel, self.gdata)
            for j, i in enumerate(self.keep):
                M = self.gdata.oMg[i]
                trans[k, j] = M.translation
                quats[k, j] = pin.Quaternion(M.rotation).coeffs()
        for k in range(1, F):  # one hemisphere per track: interpolation takes the short way
            flip = np.sum(quats[k] * quats[k - 1], axis=1) < 0
            quats[k, flip] *= -1
        return trans, quats

    def ee_path(self, qs: np.ndarray) -> np.ndarray:
        """End-effector positions (F, 3) [m]."""
        return np.array([self.robot.ee_position(q, self.data) for q in qs])


def _corners(
    geometries: list[_Geometry], poses: list[tuple[np.ndarray, np.ndarray]], which: list[int]
) -> np.ndarray:
    """World corners (K, 3) [m] of the bounding boxes of geometries ``which``, over the frames.

    At most 200 frames, evenly spread, are used.
    """
    points = [np.empty((0, 3))]
    for trans, quats in poses:
        frames = _decimate(len(trans), 200)
        for g in which:
            R = _rotations(quats[frames, g])  # (F, 3, 3)
            world = trans[frames, g, None, :] + geometries[g].corners @ R.transpose(0, 2, 1)
            points.append(world.reshape(-1, 3))
    return np.concatenate(points)


def _describe(obj: pin.GeometryObject, j: int) -> _Geometry:
    geometry = obj.geometry.clone()  # computing the bounds must not touch the robot's geometry
    geometry.computeLocalAABB()
    lo, hi = np.array(geometry.aabb_local.min_), np.array(geometry.aabb_local.max_)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi >= lo)):
        lo = hi = np.zeros(3)
    box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return _Geometry(
        source=f"{_LIB}/{obj.name}",
        node=f"g{j:02d}_" + obj.name.replace("/", "_"),
        joint=int(obj.parentJoint),
        scale=np.diag([*obj.meshScale, 1.0]),
        corners=box * np.asarray(obj.meshScale),
    )


def _library_commands(robot: Robot, gmodel: pin.GeometryModel) -> tuple[list[dict], set[str]]:
    """Load the geometry once, hidden, with pinocchio's MeshcatVisualizer; record the commands."""
    meshcat, _, MeshcatVisualizer = meshcat_modules()

    class CommandLog:
        """Stands in for a Meshcat window: records the lowered commands in order."""

        def __init__(self) -> None:
            self.commands: list[dict] = []

        def send(self, command: Any) -> None:
            self.commands.append(command.lower())

    log = CommandLog()
    viz = MeshcatVisualizer(robot.model, None, gmodel)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.initViewer(viewer=meshcat.Visualizer(window=log))
        viz.loadViewerModel(rootNodeName="_lib")
    for w in caught:
        warnings.warn(f"robot {robot.name!r}: {w.message}", VSSWarning, stacklevel=5)
    loaded = {c["path"] for c in log.commands if c.get("type") == "set_object"}
    return log.commands, loaded


def _display_geometry(robot: Robot) -> pin.GeometryModel:
    gm = robot.visual_model
    if gm is not None and gm.ngeoms > 0:
        return gm
    warnings.warn(
        f"robot {robot.name!r} has no visual geometry; it is drawn as a stick figure",
        VSSWarning,
        stacklevel=5,
    )
    return stick_figure(robot)


def stick_figure(robot: Robot) -> pin.GeometryModel:
    """A visual model of spheres at the joints and cylinders between them and to the end effector."""
    import coal

    model = robot.model
    segments = [
        (model.parents[k], model.jointPlacements[k].translation.copy()) for k in range(2, model.njoints)
    ]
    ee = model.frames[robot.ee_frame_id]
    segments.append((ee.parentJoint, ee.placement.translation.copy()))
    reach = sum(float(np.linalg.norm(v)) for _, v in segments) or 1.0
    radius = max(0.004, 0.025 * reach)
    gm = pin.GeometryModel()
    for j in range(1, model.njoints):
        obj = pin.GeometryObject(f"joint_{j}", j, pin.SE3.Identity(), coal.Sphere(1.6 * radius))
        obj.meshColor = np.array([0.25, 0.25, 0.28, 1.0])
        gm.addGeometryObject(obj)
    z = np.array([0.0, 0.0, 1.0])
    for n, (j, v) in enumerate(segments):
        length = float(np.linalg.norm(v))
        if j == 0 or length < 1e-9:
            continue
        R = pin.Quaternion.FromTwoVectors(z, v / length).toRotationMatrix()
        obj = pin.GeometryObject(f"link_{n}", j, pin.SE3(R, v / 2.0), coal.Cylinder(radius, length))
        obj.meshColor = np.array([0.95, 0.55, 0.15, 1.0])
        gm.addGeometryObject(obj)
    return gm


# ---------------------------------------------------------------------------
# Overlays
# ---------------------------------------------------------------------------


def _overlay_values(
    robot: Robot,
    overlay: Overlay,
    q: np.ndarray,
    q_ref: np.ndarray | None,
    s: object | None,
    phi: object | None,
    error_scale: float | None,
) -> tuple[np.ndarray, dict]:
    """Per-sample, per-DOF values in [0, 1] for the link colours, and the colour bar."""
    n, nv = len(q), robot.nv
    if overlay is Overlay.TRACKING_ERROR:
        if q_ref is None:
            raise InputError("overlay='error' colours the tracking error and needs `q_ref`")
        err = np.abs(np.array([robot.difference(a, b) for a, b in zip(q, q_ref, strict=True)]))
        scale = max(float(err.max()), 1e-9) if error_scale is None else positive(error_scale, "error_scale")
        bar = {"label": "|q_ref,i − q_i| [rad]", "min": "0", "max": f"≥ {scale:.3g}"}
        return np.clip(err / scale, 0.0, 1.0), bar
    if s is None or phi is None:
        raise InputError("overlay='sliding' colours |s_i|/Φ_i and needs `s` and `phi`")
    s_arr = np.asarray(s, dtype=float)
    if s_arr.shape != (n, nv) or not np.all(np.isfinite(s_arr)):
        raise InputError(f"`s` must be finite with shape ({n}, {nv}) [rad/s], got shape {s_arr.shape}")
    try:
        phi_arr = np.broadcast_to(np.asarray(phi, dtype=float), (n, nv))
    except ValueError:
        phi_arr = None
    if phi_arr is None or not np.all(np.isfinite(phi_arr)) or np.any(phi_arr <= 0):
        raise InputError(
            f"`phi` must be positive and finite: a scalar, or of shape ({nv},) or ({n}, {nv}) "
            f"[rad/s], got shape {np.shape(phi)}"
        )
    bar = {"label": "|s_i| / Φ_i (red: outside the boundary layer)", "min": "0", "max": "≥ 1"}
    return np.clip(np.abs(s_arr) / phi_arr, 0.0, 1.0), bar


def _link_colors(robot: Robot, geometries: list[_Geometry], values: np.ndarray) -> np.ndarray:
    """Colour (F, G, 3) of each geometry from its joint's value; the base stays neutral."""
    rgb = np.empty((len(values), len(geometries), 3))
    for g, geo in enumerate(geometries):
        if geo.joint == 0:
            rgb[:, g] = _NEUTRAL_RGB
        else:
            rgb[:, g] = colormap(values[:, robot.model.joints[geo.joint].idx_v])
    return rgb


def colormap(v: np.ndarray) -> np.ndarray:
    """Green (0) → yellow (0.5) → red (1); shape (..., 3)."""
    x = np.clip(np.asarray(v, dtype=float), 0.0, 1.0) * (len(_COLORMAP) - 1)
    i = np.minimum(np.floor(x).astype(int), len(_COLORMAP) - 2)
    f = (x - i)[..., None]
    return _COLORMAP[i] * (1.0 - f) + _COLORMAP[i + 1] * f


# ---------------------------------------------------------------------------
# Camera and paths
# ---------------------------------------------------------------------------


def _view_direction(points: np.ndarray) -> np.ndarray:
    """Unit vector from the scene towards the camera (z up).

    The camera looks along the direction in which the motion varies least (the
    normal of its best-fitting plane), so that the motion is seen spread out:
    face on for an arm in a vertical plane. The view is raised a little, and
    motion in a horizontal plane is seen from a three-quarter view above.
    """
    rel = points - points.mean(axis=0)
    w, V = np.linalg.eigh(rel.T @ rel / max(len(rel), 1))
    n = V[:, 0]
    if w[-1] <= 1e-12 or abs(n[2]) > 0.9:  # no motion, or motion in a horizontal plane
        d = np.array([1.0, -1.0, 1.2])
    else:
        n = np.array([n[0], n[1], 0.0]) / math.hypot(n[0], n[1])
        if n @ np.array([0.3, -1.0, 0.0]) < 0:
            n = -n
        d = n + np.array([0.0, 0.0, 0.25 if w[0] < 0.02 * w[1] else 0.45])
    return d / np.linalg.norm(d)


def _camera_basis(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Right and up unit vectors of a camera looking along ``-direction``."""
    forward = -direction
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward)


def _fit_camera(
    points: np.ndarray,
    direction: np.ndarray,
    *,
    vfov_deg: float = 75.0,
    aspect: float = 4.0 / 3.0,
    margin: float = 1.06,
) -> tuple[np.ndarray, np.ndarray]:
    """Camera target and position [m] that frame ``points`` in Meshcat's 75° camera.

    The camera looks along ``-direction``; the target is centred on the
    points' projection, so that the framing is balanced on screen, and the
    camera comes as close as the points allow (``aspect``: the narrowest
    width/height ratio of the window expected).
    """
    right, up = _camera_basis(direction)
    tan_v = math.tan(math.radians(vfov_deg) / 2.0)
    tan_h = tan_v * aspect
    target = (np.min(points, axis=0) + np.max(points, axis=0)) / 2.0

    def distance_for(target: np.ndarray) -> float:
        rel = points - target
        need = np.maximum(np.abs(rel @ right) / tan_h, np.abs(rel @ up) / tan_v) + rel @ direction
        return max(float(np.max(need)) * margin, 0.05)

    for _ in range(4):  # re-centre on screen; the projection depends on the distance
        distance = distance_for(target)
        rel = points - target
        depth = distance - rel @ direction
        x, y = (rel @ right) / depth, (rel @ up) / depth
        shift = (x.max() + x.min()) / 2.0 * right + (y.max() + y.min()) / 2.0 * up
        target = target + distance * shift
    return target, target + distance_for(target) * direction


def _tube(points: np.ndarray, radius: float, sides: int = 8) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices (M·sides, 3) and triangles of a tube of ``radius`` [m] along a polyline."""
    pts = np.asarray(points, dtype=float)
    kept = [pts[0]] if len(pts) else []
    for p in pts[1:]:
        if np.linalg.norm(p - kept[-1]) > 0.05 * radius:
            kept.append(p)
    if len(kept) < 2:
        return None
    p = np.array(kept)
    seg = np.diff(p, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    tangent = np.concatenate([seg[:1], seg[:-1] + seg[1:], seg[-1:]])
    turned = np.linalg.norm(tangent, axis=1) < 1e-6  # the path turns back: follow the next segment
    tangent[turned] = np.concatenate([seg, seg[-1:]])[turned]
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.cross(tangent[0], np.eye(3)[np.argmin(np.abs(tangent[0]))])
    normals = np.empty_like(p)
    for i, tan in enumerate(tangent):  # parallel transport: no twist
        candidate = normal - (normal @ tan) * tan
        if np.linalg.norm(candidate) < 1e-9:
            candidate = np.cross(tan, np.eye(3)[np.argmin(np.abs(tan))])
        normal = candidate / np.linalg.norm(candidate)
        normals[i] = normal
    binormals = np.cross(tangent, normals)
    angle = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(angle)[None, :, None] * normals[:, None] + np.sin(angle)[None, :, None] * binormals[:, None]
    vertices = (p[:, None, :] + radius * ring).reshape(-1, 3)
    a = np.arange(len(p) - 1)[:, None] * sides + np.arange(sides)[None, :]
    b = a - np.arange(sides)[None, :] + (np.arange(sides)[None, :] + 1) % sides
    c, d = a + sides, b + sides
    faces = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)], axis=1).reshape(-1, 3)
    return vertices.astype(np.float32), faces.astype(np.uint32)


# ---------------------------------------------------------------------------
# Validation and small helpers
# ---------------------------------------------------------------------------


def meshcat_modules() -> tuple[Any, Any, Any]:
    """Import meshcat, meshcat.geometry and pinocchio's MeshcatVisualizer, or explain."""
    try:
        with warnings.catch_warnings():  # meshcat 0.3 imports pyzmq's deprecated ioloop
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.geometry as mg
            from pinocchio.visualize import MeshcatVisualizer
    except ImportError as exc:
        raise MissingExtraError("meshcat", "viz") from exc
    return meshcat, mg, MeshcatVisualizer


def as_times(t: object) -> np.ndarray:
    """A copy of ``t`` as a non-empty, finite, strictly increasing vector [s]."""
    arr = np.array(t, dtype=float, copy=True)
    if arr.ndim != 1 or arr.size == 0:
        raise InputError(f"`t` must be a non-empty vector of sample times [s], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError("`t` must be finite")
    if np.any(np.diff(arr) <= 0):
        raise InputError("`t` must be strictly increasing [s]")
    return arr


def as_configurations(robot: Robot, q: object, n: int, name: str) -> np.ndarray:
    """A copy of ``q`` as a finite (n, nq) array."""
    arr = np.array(q, dtype=float, copy=True)
    if arr.shape != (n, robot.nq):
        raise InputError(f"`{name}` must have shape ({n}, {robot.nq}) (N samples, nq), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must be finite")
    return arr


def positive(value: object, name: str) -> float:
    """``value`` as a positive finite float, or InputError."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"`{name}` must be a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"`{name}` must be positive and finite, got {value!r}")
    return x


def frame_indices(times: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the last sample at or before each 1/fps tick, the last sample included."""
    grid = times[0] + np.arange(0.0, times[-1] - times[0] + 1e-12, 1.0 / fps)
    idx = np.clip(np.searchsorted(times, grid + 1e-9, side="right") - 1, 0, len(times) - 1)
    return np.unique(np.append(idx, len(times) - 1))


def _decimate(n: int, limit: int) -> np.ndarray:
    """At most ``limit`` evenly spread indices of 0..n-1, the first and last included."""
    if n <= limit:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def _rotations(quats: np.ndarray) -> np.ndarray:
    """Rotation matrices (K, 3, 3) of unit quaternions (K, 4) stored x y z w."""
    x, y, z, w = np.asarray(quats).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def _f32(a: np.ndarray) -> Any:
    import umsgpack

    return umsgpack.Ext(_FLOAT32_EXT, np.ascontiguousarray(a, dtype="<f4").tobytes())


def _prop(path: str, key: str, value: Any) -> dict:
    return {"type": "set_property", "path": path, "property": key, "value": value}


def _transform(path: str, T: np.ndarray) -> dict:
    return {"type": "set_transform", "path": path, "matrix": T.T.ravel().tolist()}


def _set_object(path: str, obj: Any) -> dict:
    meshcat = meshcat_modules()[0]
    node = meshcat.path.Path(tuple(path.strip("/").split("/")))
    return meshcat.commands.SetObject(obj, path=node).lower()


def pack(command: dict) -> bytes:
    """The msgpack bytes of a lowered command, as the Meshcat viewer reads them."""
    import umsgpack

    return umsgpack.packb(command)


def _hex(rgb: Sequence[float]) -> int:
    r, g, b = (round(255 * float(np.clip(c, 0.0, 1.0))) for c in rgb)
    return (r << 16) | (g << 8) | b


def _css(rgb: Sequence[float]) -> str:
    return f"#{_hex(rgb):06x}"
