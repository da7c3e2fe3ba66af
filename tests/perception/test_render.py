"""The synthetic sensor against hand-computed geometry and its noise model's statistics."""

from __future__ import annotations

import numpy as np

from perception.render import SensorNoise, T_world_optical, camera_for
from tamp.geometry import Pose2
from tamp.world import Workspace

WS = Workspace((0.635, -0.275, 0.93), (0.985, 0.275, 1.27), 0.01)


def _empty(robot):
    return camera_for(robot.head_camera, WS, [])


def test_exact_render_puts_floor_and_back_wall_points_on_their_planes(robot_spec):
    cam = _empty(robot_spec)
    T = T_world_optical(robot_spec.head_camera, Pose2(0.0, 0.0, 0.0))
    frame = cam.render(T)
    pts, _, labels = frame.world_points(T)
    inside = (
        (pts[:, 1] > WS.min_m[1] + 0.01) & (pts[:, 1] < WS.max_m[1] - 0.01) & (labels == frame.names.index("board"))
    )
    floor = (
        inside & (pts[:, 2] < WS.min_m[2] + 0.005) & (pts[:, 0] > WS.min_m[0] + 0.01) & (pts[:, 0] < WS.max_m[0] - 0.01)
    )
    back = (
        inside & (pts[:, 0] > WS.max_m[0] - 0.005) & (pts[:, 2] > WS.min_m[2] + 0.01) & (pts[:, 2] < WS.max_m[2] - 0.01)
    )
    assert floor.sum() > 1000 and back.sum() > 1000
    assert np.abs(pts[floor, 2] - WS.min_m[2]).max() < 1e-4
    assert np.abs(pts[back, 0] - WS.max_m[0]).max() < 1e-4
    # The pixel nearest the principal point looks within a pixel of the optical axis (open3d puts
    # pixel centres at +0.5).
    centre = frame.points[int(round(robot_spec.head_camera.cy_px)), int(round(robot_spec.head_camera.cx_px))]
    assert (
        abs(centre[0] / centre[2]) <= 1.01 / robot_spec.head_camera.fx_px
        and abs(centre[1] / centre[2]) <= 1.01 / robot_spec.head_camera.fy_px
    )


def test_noise_grows_with_the_square_of_range_and_is_seeded(robot_spec):
    cam = _empty(robot_spec)
    T = T_world_optical(robot_spec.head_camera, Pose2(0.0, 0.0, 0.0))
    exact = cam.render(T)
    noise = SensorNoise(
        disparity_subpixel=1e6, grazing_start_deg=89.0, grazing_end_deg=90.0, dropout=0.0
    )  # Gaussian part only
    a = cam.render(T, np.random.default_rng(3), noise)
    b = cam.render(T, np.random.default_rng(3), noise)
    assert np.array_equal(a.points, b.points, equal_nan=True) and np.array_equal(a.rgb, b.rgb)
    ok = exact.valid() & a.valid()
    z = exact.points[..., 2][ok]
    dz = (a.points[..., 2] - exact.points[..., 2])[ok]
    near, far = (z > 0.7) & (z < 0.8), (z > 1.4) & (z < 1.6)
    ratio = dz[far].std() / dz[near].std()
    expected = (np.mean(z[far] ** 2)) / (np.mean(z[near] ** 2))
    assert abs(ratio / expected - 1) < 0.1
    assert abs(dz[near].std() / (noise.depth_sigma_per_m2 * np.mean(z[near] ** 2)) - 1) < 0.1


def test_grazing_surfaces_lose_returns(robot_spec):
    cam = _empty(robot_spec)
    T = T_world_optical(robot_spec.head_camera, Pose2(0.0, 0.0, 0.0))
    exact = cam.render(T)
    noisy = cam.render(T, np.random.default_rng(0), SensorNoise())
    # The side walls are seen nearly edge-on; the back wall face-on.
    lost = exact.valid() & ~noisy.valid()
    assert 0.002 < lost.mean() < 0.5
