"""A ROS 2 bag as a user's robot records one, written with mcap's ROS 2 writer: head clouds,
odometry, and /tf or not (for the tests of `tamp replan` on bags)."""

from __future__ import annotations

import math

import numpy as np

from bridge.recording import planar
from bridge.schema import encode_cloud
from tamp.geometry import Pose2
from tests.conftest import ROOT

SCENE_A = ROOT / "configs/scenes/a.yaml"


def write_bag(path, views: list, with_tf: bool, cloud_topic: str = "/camera/depth/points", clouds: bool = True):
    """A bag as `ros2 bag record` writes it, with mcap's ROS 2 writer (not ours): head clouds of
    scene a rendered with noise from base poses in the scene's frame (a Pose2, or the index of a
    candidate), odometry, and (optionally) /tf in a `map` frame where the scene's origin is at
    (1.5, -0.7, 30 deg)."""
    from mcap_ros2.writer import Writer as Ros2Writer
    from rosbags.typesys import Stores, get_typestore

    from perception.render import T_BODY_OPTICAL, SensorNoise, T_world_optical, camera_for, render_items
    from tamp.problem import build_problem
    from tamp.visibility import T_world_base, transform_from_xyz_rpy
    from tamp.world import load_scene

    ts = get_typestore(Stores.ROS2_HUMBLE)
    scene = load_scene(SCENE_A)
    poses = build_problem(scene).robot_poses
    cam = scene.robot.head_camera
    camera = camera_for(
        cam,
        scene.workspace,
        render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose)),
    )
    T_map_start = T_world_base(Pose2(1.5, -0.7, 30.0))
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schema = {
            t: w.register_msgdef(t, ts.generate_msgdef(t, ros_version=2)[0])
            for t in ("sensor_msgs/msg/PointCloud2", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage")
        }

        def stamp(t_ns):
            return {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}

        def tf_item(t_ns, parent, child, T):
            from bridge.recording import _quaternion

            x, y, z, qw = _quaternion(T[:3, :3])
            return {
                "header": {"stamp": stamp(t_ns), "frame_id": parent},
                "child_frame_id": child,
                "transform": {
                    "translation": {"x": T[0, 3], "y": T[1, 3], "z": T[2, 3]},
                    "rotation": {"x": x, "y": y, "z": z, "w": qw},
                },
            }

        if with_tf:
            mount = transform_from_xyz_rpy(cam.xyz_m, cam.rpy_deg)
            w.write_message(
                "/tf_static",
                schema["tf2_msgs/msg/TFMessage"],
                {
                    "transforms": [
                        tf_item(0, "base_link", "head_camera_link", mount),
                        tf_item(0, "head_camera_link", "head_optical", T_BODY_OPTICAL),
                    ]
                },
                0,
                0,
            )
        for k, view in enumerate(views):
            base = poses.poses[view] if isinstance(view, int) else view
            t_ns = (k + 1) * 5 * 10**9
            T_map_base = T_map_start @ T_world_base(base)
            if with_tf:
                w.write_message(
                    "/tf",
                    schema["tf2_msgs/msg/TFMessage"],
                    {"transforms": [tf_item(t_ns, "map", "base_link", T_map_base)]},
                    t_ns,
                    t_ns,
                )
            b = planar(T_map_base)
            q = {
                "x": 0.0,
                "y": 0.0,
                "z": math.sin(math.radians(b.yaw_deg) / 2),
                "w": math.cos(math.radians(b.yaw_deg) / 2),
            }
            w.write_message(
                "/odom",
                schema["nav_msgs/msg/Odometry"],
                {
                    "header": {"stamp": stamp(t_ns), "frame_id": "odom"},
                    "child_frame_id": "base_link",
                    "pose": {
                        "pose": {"position": {"x": b.x_m, "y": b.y_m, "z": 0.0}, "orientation": q},
                        "covariance": [0.0] * 36,
                    },
                    "twist": {
                        "twist": {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                        "covariance": [0.0] * 36,
                    },
                },
                t_ns,
                t_ns,
            )
            if not clouds:
                continue
            frame = camera.render(T_world_optical(cam, base), np.random.default_rng(k), SensorNoise())
            cdr = encode_cloud(t_ns, "head_optical" if with_tf else "camera", frame.points, frame.rgb)
            msg = ts.deserialize_cdr(cdr, "sensor_msgs/msg/PointCloud2")
            w.write_message(
                cloud_topic,
                schema["sensor_msgs/msg/PointCloud2"],
                {
                    "header": {"stamp": stamp(t_ns), "frame_id": msg.header.frame_id},
                    "height": msg.height,
                    "width": msg.width,
                    "fields": [
                        {"name": p.name, "offset": p.offset, "datatype": p.datatype, "count": p.count}
                        for p in msg.fields
                    ],
                    "is_bigendian": False,
                    "point_step": msg.point_step,
                    "row_step": msg.row_step,
                    "data": bytes(msg.data),
                    "is_dense": False,
                },
                t_ns,
                t_ns,
            )
        w.finish()
    return scene, poses
