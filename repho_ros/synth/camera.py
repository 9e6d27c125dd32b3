"""A Kinect-like camera placed in front of the person, for writing camera-frame formats.

The camera frame is OpenCV's (x right, y down, z forward), like BEHAVE's Kinect colour camera.
``camera_from_world`` (4, 4) maps world points (Z up) into it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.config import doc_field


@dataclass
class CameraConfig:
    """Where the synthetic camera stands relative to the person."""

    distance_m: tuple = doc_field((2.5, 3.5), "range of the horizontal camera-to-person distance [m]")
    height_m: tuple = doc_field((1.1, 1.3), "range of the camera height above the floor [m]")
    azimuth_rad: float = doc_field(0.6, "camera azimuth off the person's facing direction, uniform in +-this [rad]")
    target_height_m: float = doc_field(0.85, "height of the point the camera looks at [m]")


#: World up (+Z), the default ``up`` of :func:`look_at`.
WORLD_UP = np.array([0.0, 0.0, 1.0])


def look_at(eye_m: np.ndarray, target_m: np.ndarray, up: np.ndarray = WORLD_UP) -> np.ndarray:
    """``camera_from_world`` (4, 4) of an OpenCV camera at ``eye_m`` looking at ``target_m``."""
    z = np.asarray(target_m, float) - np.asarray(eye_m, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    world_from_cam = np.eye(4)
    world_from_cam[:3, :3] = np.stack([x, y, z], axis=-1)
    world_from_cam[:3, 3] = eye_m
    return np.linalg.inv(world_from_cam)


def make_camera(
    person_xy: np.ndarray, facing: np.ndarray, rng: np.random.Generator, cfg: CameraConfig | None = None
) -> np.ndarray:
    """A camera ``camera_from_world`` (4, 4) in front of a person at ``person_xy`` facing ``facing`` (3,)."""
    cfg = cfg or CameraConfig()
    dist = rng.uniform(*cfg.distance_m)
    height = rng.uniform(*cfg.height_m)
    az = rng.uniform(-cfg.azimuth_rad, cfg.azimuth_rad) + np.arctan2(facing[1], facing[0])
    eye = np.array([person_xy[0] + dist * np.cos(az), person_xy[1] + dist * np.sin(az), height])
    target = np.array([person_xy[0], person_xy[1], cfg.target_height_m])
    return look_at(eye, target)


def camera_centre(camera_from_world: np.ndarray) -> np.ndarray:
    """Camera position (3,) in the world [m]."""
    cw = np.asarray(camera_from_world, float)
    return -cw[:3, :3].T @ cw[:3, 3]


def viewing_axis(camera_from_world: np.ndarray) -> np.ndarray:
    """The camera's optical axis (its +z) as a world direction (3,)."""
    return np.asarray(camera_from_world, float)[2, :3].copy()
