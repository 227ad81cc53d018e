"""Conventions and conversions: pixel↔world, angle wrapping, rectangle corners, rotations, widths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasprefine.geometry import (
    metres_to_pixels,
    min_caliper_width,
    pixel_to_world,
    pixels_to_metres,
    quat_geodesic_angle,
    rect_corners,
    world_to_pixel,
)
from grasprefine.types import CameraModel, GraspRect, wrap_angle_deg

CAMERA = CameraModel.from_fovy(640, 480, 45.0, (0.0, 0.0, 0.7))


def test_intrinsics_follow_the_vertical_field_of_view():
    assert CAMERA.fy == pytest.approx(240.0 / math.tan(math.radians(22.5)))
    assert (CAMERA.cx, CAMERA.cy) == (320.0, 240.0)


@pytest.mark.parametrize("u, v", [(320.0, 240.0), (0.5, 0.5), (639.5, 0.5), (0.5, 479.5), (639.5, 479.5)])
@pytest.mark.parametrize("depth", [0.62, 0.7])
def test_pixel_world_round_trip_within_a_millimetre(u, v, depth):
    point = pixel_to_world(CAMERA, u, v, depth)
    back_u, back_v, back_depth = world_to_pixel(CAMERA, point)
    again = pixel_to_world(CAMERA, back_u, back_v, back_depth)
    assert np.linalg.norm(again - point) < 1e-3
    assert (back_u, back_v, back_depth) == pytest.approx((u, v, depth), abs=1e-9)


def test_image_axes_map_to_world_axes():
    right = pixel_to_world(CAMERA, 420, 240, 0.7)
    down = pixel_to_world(CAMERA, 320, 340, 0.7)
    assert right[0] > 0 and right[1] == pytest.approx(0)
    assert down[1] < 0 and down[0] == pytest.approx(0)
    assert pixel_to_world(CAMERA, 320, 240, 0.7) == pytest.approx([0, 0, 0])


def test_length_conversions_are_inverse():
    assert metres_to_pixels(CAMERA, pixels_to_metres(CAMERA, 80.0, 0.66), 0.66) == pytest.approx(80.0)


@pytest.mark.parametrize(("theta", "wrapped"), [(0, 0), (90, -90), (-90, -90), (135, -45), (-100, 80), (270, -90)])
def test_wrap_angle(theta, wrapped):
    assert wrap_angle_deg(theta) == pytest.approx(wrapped)


def test_rect_axis_is_counter_clockwise_on_screen():
    # 90° points up on screen: towards smaller rows.
    assert GraspRect(0, 0, -90, 10).axis() == pytest.approx([0, 1], abs=1e-12)
    assert GraspRect(0, 0, 45, 10).axis() == pytest.approx([math.sqrt(0.5), -math.sqrt(0.5)])


def test_rect_corners_span_opening_and_jaw_size():
    corners = rect_corners(GraspRect(100, 50, 0, 40), jaw_size_px=10)
    assert corners[:, 0].min() == pytest.approx(80) and corners[:, 0].max() == pytest.approx(120)
    assert corners[:, 1].min() == pytest.approx(45) and corners[:, 1].max() == pytest.approx(55)


def test_rect_rejects_bad_values():
    with pytest.raises(ValueError, match="opening"):
        GraspRect(1, 1, 0, 0)
    with pytest.raises(ValueError, match="finite"):
        GraspRect(float("nan"), 1, 0, 5)


def _quat_about_z(angle):
    return np.array([math.cos(angle / 2), 0, 0, math.sin(angle / 2)])


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.3, 2.0, math.pi])
def test_geodesic_angle_of_known_rotations(angle):
    assert quat_geodesic_angle(_quat_about_z(0.2), _quat_about_z(0.2 + angle)) == pytest.approx(angle, abs=1e-9)
    assert quat_geodesic_angle(_quat_about_z(angle), -_quat_about_z(angle)) == pytest.approx(0.0, abs=1e-9)


def test_min_caliper_width_of_a_rotated_rectangle():
    corners = np.array([[-5, -1], [5, -1], [5, 1], [-5, 1]], dtype=float)
    rotation = np.array([[math.cos(0.4), -math.sin(0.4)], [math.sin(0.4), math.cos(0.4)]])
    width, direction = min_caliper_width(corners @ rotation.T)
    assert width == pytest.approx(2.0)
    assert abs(math.cos(direction - (0.4 + math.pi / 2))) == pytest.approx(1.0)
    assert min_caliper_width(np.array([[0, 0], [1, 1], [2, 2]], dtype=float))[0] == 0.0
