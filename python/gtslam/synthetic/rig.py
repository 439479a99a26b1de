"""The robot's downward-facing camera rig: intrinsics, lens distortion and a slightly tilted
mounting."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gtslam.camera import Camera
from gtslam.lens import Distortion
from gtslam.rotations import rot_x, rot_y, rot_z


@dataclass(frozen=True, slots=True)
class Rig:
    """A pinhole camera looking down from ``height_m`` above the robot's floor origin.

    ``focal_px`` is ``(fx, fy)``, ``principal_offset_px`` the principal point's offset from the
    image centre. The camera sits at ``(forward_m, left_m, height_m)`` in the robot frame and
    is tilted from nadir by ``pitch_deg`` (about the robot's y axis; positive looks backwards)
    and ``roll_deg`` (about its x axis), then turned by ``yaw_deg`` about the vertical.
    ``distortion`` is the lens's (``None``: a rectified pinhole).
    """

    width: int
    height: int
    focal_px: tuple[float, float]
    principal_offset_px: tuple[float, float] = (0.0, 0.0)
    height_m: float = 0.72
    forward_m: float = 0.0
    left_m: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    yaw_deg: float = 0.0
    distortion: Distortion | None = None

    def camera(self) -> Camera:
        """The :class:`gtslam.camera.Camera` (``T_RC`` in the camera body-frame convention)."""
        fx, fy = self.focal_px
        cx = (self.width - 1) / 2 + self.principal_offset_px[0]
        cy = (self.height - 1) / 2 + self.principal_offset_px[1]
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        T_RC = np.eye(4)
        T_RC[:3, :3] = (
            rot_z(math.radians(self.yaw_deg))
            @ rot_x(math.radians(self.roll_deg))
            @ rot_y(math.pi / 2 + math.radians(self.pitch_deg))
        )
        T_RC[:3, 3] = (self.forward_m, self.left_m, self.height_m)
        return Camera(K, T_RC, self.width, self.height, self.distortion)
