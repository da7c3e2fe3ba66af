"""The open3d calls perception needs, over plain arrays: downsampling, normals, clustering,
FPFH features and ICP. open3d types stay inside this module."""

from __future__ import annotations

import numpy as np
import open3d as o3d


def _cloud(points: np.ndarray, rgb: np.ndarray | None = None) -> o3d.geometry.PointCloud:
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    if rgb is not None:
        pc.colors = o3d.utility.Vector3dVector(np.asarray(rgb, dtype=np.float64) / 255.0)
    return pc


def voxel_down(points: np.ndarray, rgb: np.ndarray, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and colours averaged per voxel."""
    pc = _cloud(points, rgb).voxel_down_sample(voxel_m)
    return np.asarray(pc.points), np.asarray(pc.colors) * 255.0


def normals(points: np.ndarray, radius_m: float, max_nn: int = 30, towards: np.ndarray | None = None) -> np.ndarray:
    """Unit normals from local planes, flipped to face the viewpoint `towards`."""
    pc = _cloud(points)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn))
    n = np.asarray(pc.normals).copy()
    if towards is not None:
        flip = np.sum(n * (np.asarray(towards) - points), axis=1) < 0
        n[flip] *= -1
    return n


def clusters(points: np.ndarray, eps_m: float, min_points: int) -> np.ndarray:
    """DBSCAN labels (-1 for noise); deterministic for the same input."""
    return np.asarray(_cloud(points).cluster_dbscan(eps=eps_m, min_points=min_points, print_progress=False))


def fpfh(points: np.ndarray, normals_: np.ndarray, radius_m: float, max_nn: int = 100) -> np.ndarray:
    """(n, 33) FPFH features."""
    pc = _cloud(points)
    pc.normals = o3d.utility.Vector3dVector(np.asarray(normals_, dtype=np.float64))
    f = o3d.pipelines.registration.compute_fpfh_feature(
        pc, o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn)
    )
    return np.asarray(f.data).T.copy()


def icp(
    source: np.ndarray, target: np.ndarray, init: np.ndarray, max_distance_m: float, iterations: int = 30
) -> tuple[np.ndarray, float, float]:
    """Point-to-point ICP: the transform target <- source, the inlier fitness and RMSE."""
    result = o3d.pipelines.registration.registration_icp(
        _cloud(source),
        _cloud(target),
        max_distance_m,
        np.asarray(init, dtype=np.float64),
        o3d.pipelines.registration.TransformationEstimationPointToPoint(),
        o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=iterations),
    )
    return np.asarray(result.transformation).copy(), float(result.fitness), float(result.inlier_rmse)


class PlaneTarget:
    """A target cloud with normals from local planes, for point-to-plane ICP against it many times."""

    def __init__(self, points: np.ndarray, normal_radius_m: float) -> None:
        self._cloud = _cloud(points)
        self._cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=normal_radius_m, max_nn=30))

    def align(self, source: np.ndarray, init: np.ndarray, max_distance_m: float, iterations: int = 30) -> np.ndarray:
        """The transform target <- source, from `init`.

        Less biased than point-to-point when the two clouds sample surfaces differently (two views)."""
        result = o3d.pipelines.registration.registration_icp(
            _cloud(source),
            self._cloud,
            max_distance_m,
            np.asarray(init, dtype=np.float64),
            o3d.pipelines.registration.TransformationEstimationPointToPlane(),
            o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=iterations),
        )
        return np.asarray(result.transformation).copy()


def read_cloud(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Points and colours (0-255) of a PLY / PCD file; an empty file gives empty arrays."""
    pc = o3d.io.read_point_cloud(path)
    pts = np.asarray(pc.points)
    rgb = np.asarray(pc.colors) * 255.0 if pc.has_colors() else np.full((len(pts), 3), 128.0)
    return pts, rgb


def write_cloud(path: str, points: np.ndarray, rgb: np.ndarray) -> None:
    o3d.io.write_point_cloud(path, _cloud(points, rgb), write_ascii=False)
