"""An orbit/pan/zoom camera kept in Python (Qt- and Open3D-free).

Camera coordinates follow the pinhole (OpenCV/Open3D) convention: x right, y down, z forward.
``R`` is the world-to-camera rotation, the camera orbits ``center`` at ``distance``; the extrinsic
is ``[R | -R @ eye]`` with ``eye = center - distance * R[2]``.

The image is ``width x height`` pixels with the principal point at ``(cx, cy)`` (the image centre
unless the renderer says otherwise: a view crops its frame from the middle of a larger one, see
:mod:`.renderer`). The *home* view looks along ``home_R`` from the distance at which every vertex
fits the image with a margin (:meth:`OrbitCamera.home_distance`), so the shape fills a pane of
any aspect ratio; ``zoom`` is the distance relative to that fit, and :meth:`OrbitCamera.set_image`
keeps it when the pane is resized, so the shape keeps filling the view.

Two cameras are *linked* through their normalised state (:meth:`OrbitCamera.relative_state`):
rotation, pan offset in units of each shape's own bounding radius, and zoom relative to each
view's own home fit, so that linking two shapes of different size and position turns and zooms
them alike. While linked, a drag or wheel step on one view moves the other by the same motion
(:meth:`OrbitCamera.follow_motion`), so a view framed on its own region (a suggestion) keeps that
framing; switching the link on, or a programmatic move, copies the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Default orientation: looking along world -z with world +y up (Open3D's default front view).
HOME_ROTATION = np.diag([1.0, -1.0, -1.0])

#: Fraction of the image half-width and half-height the home view leaves to the shape.
HOME_FILL = 0.93


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _orthonormalise(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    out = u @ vt
    if np.linalg.det(out) < 0:
        u[:, -1] *= -1
        out = u @ vt
    return out


@dataclass
class OrbitCamera:
    """Orbit camera for an image of ``width x height`` pixels with vertical field of view ``fov_deg``.

    ``cx``, ``cy``: the principal point in pixels (None: the image centre, ``width / 2 - 0.5``).
    """

    width: int = 800
    height: int = 600
    fov_deg: float = 30.0
    home_center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 1.0
    R: np.ndarray = field(default_factory=lambda: HOME_ROTATION.copy())
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    distance: float = 4.0
    home_R: np.ndarray = field(default_factory=lambda: HOME_ROTATION.copy())
    cx: float | None = None
    cy: float | None = None
    points: np.ndarray | None = field(default=None, repr=False)  # the shape, relative to home_center
    #: Image rows at the top that the home view leaves free (a view's title lines are drawn there).
    top_margin: float = 0.0

    # --- set-up -------------------------------------------------------------------------------
    def fit(self, vertices: np.ndarray) -> None:
        """Frame ``vertices (n, 3)`` and make that the home view (see :meth:`home_distance`)."""
        v = np.asarray(vertices, dtype=np.float64)
        lo, hi = v.min(axis=0), v.max(axis=0)
        self.home_center = (lo + hi) / 2
        self.points = v - self.home_center
        self.radius = max(float(np.linalg.norm(self.points, axis=1).max()), 1e-9)
        self.reset()

    def set_home_rotation(self, R: np.ndarray) -> None:
        """Make ``R`` the home orientation and go home."""
        self.home_R = np.asarray(R, dtype=np.float64).copy()
        self.reset()

    def set_image(self, width: int, height: int, cx: float | None = None, cy: float | None = None) -> None:
        """A new image size (a resized pane) and principal point; the zoom relative to the home fit stays."""
        zoom = self.zoom_factor
        self.width, self.height = max(int(width), 1), max(int(height), 1)
        self.cx, self.cy = cx, cy
        self.distance = zoom * self.home_distance()

    def home_distance(self) -> float:
        """Distance at which every vertex, seen from the home orientation, fits the image.

        The shape covers :data:`HOME_FILL` of the image's half-width or half-height, whichever
        binds, so a tall body fills a tall pane and a wide one a wide pane; the height is the one
        below :attr:`top_margin`. Without vertices the bounding sphere is fitted into the smaller
        image side.
        """
        tan_y = math.tan(math.radians(self.fov_deg) / 2) * HOME_FILL * self._free_height / self.height
        tan_x = math.tan(math.radians(self.fov_deg) / 2) * HOME_FILL * self.width / self.height
        if self.points is None or not len(self.points):
            return self.radius / math.sin(math.atan(min(tan_x, tan_y)))
        p = self.points @ self.home_R.T  # camera axes: x right, y down, z away from the camera
        d = np.maximum(np.abs(p[:, 0]) / tan_x, np.abs(p[:, 1]) / tan_y) - p[:, 2]
        return float(max(d.max(), (-p[:, 2]).max() + 0.05 * self.radius, 1e-9))

    @property
    def zoom_factor(self) -> float:
        """Distance relative to the home fit (1 at home; smaller is closer)."""
        return self.distance / max(self.home_distance(), 1e-300)

    @property
    def _free_height(self) -> float:
        # the image rows below the top margin (at least half the image: a tiny pane keeps its shape)
        return max(self.height - self.top_margin, 0.5 * self.height)

    def reset(self) -> None:
        """Back to the home view: the shape fits the image below :attr:`top_margin`, centred there."""
        self.R = self.home_R.copy()
        self.distance = self.home_distance()
        # moving the camera up by half the margin moves the shape down by as many pixels
        shift = 0.5 * (self.height - self._free_height) * self.distance / self.focal
        self.center = np.array(self.home_center, dtype=np.float64) - shift * self.R[1]

    # --- matrices -----------------------------------------------------------------------------
    @property
    def eye(self) -> np.ndarray:
        """Camera position in world coordinates."""
        return self.center - self.distance * self.R[2]

    @property
    def focal(self) -> float:
        """Focal length in pixels (square pixels)."""
        return 0.5 * self.height / math.tan(math.radians(self.fov_deg) / 2)

    def intrinsic_matrix(self) -> np.ndarray:
        """3x3 pinhole matrix; the principal point defaults to the image centre (Open3D's convention)."""
        f = self.focal
        cx = self.width / 2 - 0.5 if self.cx is None else self.cx
        cy = self.height / 2 - 0.5 if self.cy is None else self.cy
        return np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])

    def extrinsic(self) -> np.ndarray:
        """4x4 world-to-camera matrix."""
        E = np.eye(4)
        E[:3, :3] = self.R
        E[:3, 3] = -self.R @ self.eye
        return E

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``(l, 2)`` (x right, y down) and camera depth ``(l,)`` of world points."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = (p - self.eye) @ self.R.T
        K = self.intrinsic_matrix()
        z = cam[:, 2]
        safe = np.where(np.abs(z) < 1e-12, 1e-12, z)
        px = np.stack([K[0, 0] * cam[:, 0] / safe + K[0, 2], K[1, 1] * cam[:, 1] / safe + K[1, 2]], axis=1)
        return px, z

    def ray(self, px: float, py: float) -> tuple[np.ndarray, np.ndarray]:
        """World-space ray ``(origin, unit direction)`` through image pixel ``(px, py)``."""
        K = self.intrinsic_matrix()
        d_cam = np.array([(px - K[0, 2]) / K[0, 0], (py - K[1, 2]) / K[1, 1], 1.0])
        d = self.R.T @ d_cam
        return self.eye.copy(), d / np.linalg.norm(d)

    # --- interaction (pixel deltas of the rendered image) ------------------------------------
    def orbit(self, dx: float, dy: float) -> None:
        """Turn the shape under the cursor: right drag turns it right, down drag turns it down."""
        k = math.pi / self.height
        D = _rot_x(k * dy) @ _rot_y(-k * dx)
        self.R = _orthonormalise(D @ self.R)

    def pan(self, dx: float, dy: float) -> None:
        """Move the shape with the cursor (the point under the centre follows the mouse)."""
        scale = self.distance / self.focal
        self.center = self.center - self.R.T @ np.array([dx, dy, 0.0]) * scale

    def zoom(self, steps: float) -> None:
        """Zoom in for positive ``steps`` (wheel notches), keeping distance in a sane range."""
        self.distance = float(np.clip(self.distance * 0.85**steps, 0.02 * self.radius, 50 * self.radius))

    def frame_point(self, point: np.ndarray, normal: np.ndarray, extent: float, fill: float = 0.45,
                    max_elevation_deg: float = 35.0) -> None:
        """Look at ``point`` from the side its surface ``normal`` faces, upright, with a disc of radius
        ``extent`` spanning ``fill`` of the smaller image side (a suggested region, framed).

        The view stays upright as in the home view (its up stays up): the camera turns about the
        home up axis to face the normal's horizontal part and looks down or up by the normal's
        elevation, at most ``max_elevation_deg``, so a point on the top of a head is seen from
        above at an angle, not from straight overhead with the body sideways.
        """
        up = -self.home_R[1]  # the home view's up direction, in world coordinates
        n = np.asarray(normal, dtype=np.float64)
        n = n / max(np.linalg.norm(n), 1e-300)
        horizontal = n - (n @ up) * up
        if np.linalg.norm(horizontal) < 1e-6:  # a normal along the up axis: keep the current heading
            horizontal = -(self.R[2] - (self.R[2] @ up) * up)
            if np.linalg.norm(horizontal) < 1e-6:
                horizontal = -self.home_R[2]
        horizontal /= np.linalg.norm(horizontal)
        limit = math.radians(max_elevation_deg)
        elevation = float(np.clip(math.asin(float(np.clip(n @ up, -1.0, 1.0))), -limit, limit))
        towards_eye = math.cos(elevation) * horizontal + math.sin(elevation) * up
        f = -towards_eye  # the camera's forward axis
        down = -(up - (up @ f) * f)
        down /= np.linalg.norm(down)
        self.R = _orthonormalise(np.stack([np.cross(down, f), down, f]))
        self.center = np.asarray(point, dtype=np.float64).copy()
        half = min(self.width, self.height) * fill / 2
        self.distance = float(np.clip(self.focal * extent / max(half, 1e-9), 0.02 * self.radius, 50 * self.radius))

    # --- linking and persistence ----------------------------------------------------------------
    def relative_state(self) -> dict:
        """Rotation, pan offset (in units of the bounding radius) and zoom relative to the home fit."""
        return {
            "R": self.R.tolist(),
            "offset": ((self.center - self.home_center) / self.radius).tolist(),
            "zoom": self.zoom_factor,
            "distance": self.distance / self.radius,
        }

    def set_relative_state(self, state: dict) -> None:
        """Apply a :meth:`relative_state` (from this camera or a linked one).

        States without ``zoom`` (older autosaves) give the distance in units of the radius.
        """
        self.R = _orthonormalise(np.asarray(state["R"], dtype=np.float64).reshape(3, 3))
        self.center = self.home_center + np.asarray(state["offset"], dtype=np.float64) * self.radius
        if "zoom" in state:
            self.distance = float(state["zoom"]) * self.home_distance()
        else:
            self.distance = float(state["distance"]) * self.radius

    def follow_motion(self, before: dict, after: dict) -> None:
        """Move as a linked camera moved from relative state ``before`` to ``after``, keeping this view's framing.

        The same turn in camera coordinates (so a drag to the right turns both shapes to the right
        on screen), the same pan in units of each shape's bounding radius along the screen axes,
        and the same zoom ratio. Two cameras in the same relative state stay in the same state.
        """
        R_before = np.asarray(before["R"], dtype=np.float64).reshape(3, 3)
        R_after = np.asarray(after["R"], dtype=np.float64).reshape(3, 3)
        offset_change = np.asarray(after["offset"], dtype=np.float64) - np.asarray(before["offset"], dtype=np.float64)
        shift = R_before @ offset_change  # along the moved camera's screen axes, in its radius
        self.center = self.center + self.R.T @ shift * self.radius
        self.R = _orthonormalise((R_after @ R_before.T) @ self.R)
        ratio = float(after["zoom"]) / max(float(before["zoom"]), 1e-300)
        self.distance = float(np.clip(self.distance * ratio, 0.02 * self.radius, 50 * self.radius))


def framing_directions(normal: np.ndarray, up: np.ndarray) -> list[np.ndarray]:
    """Directions to look at a point from, best first: its ``normal``, then turned about ``up`` by
    30-120 degrees either way and tilted 40 degrees up or down (for :meth:`OrbitCamera.frame_point`,
    when the normal's view is blocked, as by an arm hanging over the flank a suggestion is on)."""
    n = np.asarray(normal, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64) / max(np.linalg.norm(up), 1e-300)
    out = [n]
    for degrees in (30, -30, 60, -60, 90, -90, 120, -120):
        a = math.radians(degrees)  # Rodrigues' rotation of n about u
        out.append(n * math.cos(a) + np.cross(u, n) * math.sin(a) + u * (u @ n) * (1 - math.cos(a)))
    for tilt in (40, -40):
        horizontal = n - (n @ u) * u
        h = horizontal / max(np.linalg.norm(horizontal), 1e-300)
        out.append(math.cos(math.radians(tilt)) * h + math.sin(math.radians(tilt)) * u)
    return out


def home_rotation(vertices: np.ndarray) -> np.ndarray:
    """World-to-camera rotation looking along the shape's thinnest principal axis, world up kept up."""
    v = np.asarray(vertices, dtype=np.float64)
    _, _, axes = np.linalg.svd(v - v.mean(axis=0), full_matrices=False)
    f = axes[2].copy()
    for ref in (np.array([0, 0, -1.0]), np.array([0, -1.0, 0]), np.array([-1.0, 0, 0])):
        if abs(f @ ref) > 0.3:
            if f @ ref < 0:
                f = -f
            break
    up = None
    for ref in (np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), axes[0]):
        u = ref - (ref @ f) * f
        if np.linalg.norm(u) > 0.3:
            up = u / np.linalg.norm(u)
            break
    y = -up
    x = np.cross(y, f)
    return np.stack([x, y, f])
