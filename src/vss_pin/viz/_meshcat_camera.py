"""Where the camera looks from, how close it comes, and the tubes that draw the paths.

World coordinates are z up [m].
"""

from __future__ import annotations

import math

import numpy as np


def view_direction(points: np.ndarray) -> np.ndarray:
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


def camera_basis(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Right and up unit vectors of a camera looking along ``-direction``."""
    forward = -direction
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward)


def fit_camera(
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
    right, up = camera_basis(direction)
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


def path_tube(points: np.ndarray, radius: float, sides: int = 8) -> tuple[np.ndarray, np.ndarray] | None:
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
