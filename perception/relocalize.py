"""Base relocalisation before an arm motion (thesis 4.4.4): kiss-icp registration of the
current head cloud against the previous view, wheel odometry as the initial guess.

The base moves on the floor, so the result is projected onto SE(2) (x, y, yaw); the camera's
height, roll and pitch are the mounting's. Registration runs coarse to fine: a wide
correspondence distance first so odometry errors of 10 cm / 10 degrees still converge.
kiss-icp types stay inside this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from kiss_icp.mapping import VoxelHashMap
from kiss_icp.registration import Registration
from kiss_icp.voxelization import voxel_down_sample
from scipy.spatial import cKDTree

from perception.pointcloud import PlaneTarget
from tamp.errors import PerceptionError
from tamp.geometry import Pose2, canonical_pose
from tamp.robot_file import CameraSpec
from tamp.visibility import T_world_base

GROUND_CUT_M = 0.05
"""Points lower than this above the floor are ground."""


@dataclass(frozen=True, eq=False)
class ViewCoverage:
    """What the map's view could see: its depth image, where it stood and its pinhole. A scan point
    outside that image, or behind the surface it saw there, cannot lie on the map however well the
    scan is placed; a view from beside the cell sees the room and the shelf's outer side the start
    view never did, so only the rest says how well it is placed."""

    depth_m: np.ndarray
    """(h, w) optical-frame depth of the view, NaN where it had no return, m."""
    T_optical_world: np.ndarray
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    behind_m: float = 0.03
    """A scan point this far behind what the view saw along its ray was hidden from it, m."""

    @classmethod
    def of_view(cls, points_optical: np.ndarray, T_world_optical: np.ndarray, camera: CameraSpec) -> ViewCoverage:
        """The coverage of an organised cloud (h, w, 3) taken from `T_world_optical`."""
        return cls(
            np.asarray(points_optical[..., 2], dtype=np.float64),
            np.linalg.inv(T_world_optical),
            camera.fx_px,
            camera.fy_px,
            camera.cx_px,
            camera.cy_px,
        )

    def covers(self, points_world: np.ndarray) -> np.ndarray:
        """Which points (n, 3, world frame) the view could have seen."""
        p = points_world @ self.T_optical_world[:3, :3].T + self.T_optical_world[:3, 3]
        z = p[:, 2]
        h, w = self.depth_m.shape
        ahead = z > 1e-3
        u = np.full(len(p), -1)
        v = np.full(len(p), -1)
        u[ahead] = np.round(self.fx_px * p[ahead, 0] / z[ahead] + self.cx_px).astype(int)
        v[ahead] = np.round(self.fy_px * p[ahead, 1] / z[ahead] + self.cy_px).astype(int)
        inside = ahead & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        depth = np.full(len(p), np.nan)
        depth[inside] = self.depth_m[v[inside], u[inside]]
        with np.errstate(invalid="ignore"):
            return inside & np.isfinite(depth) & (z <= depth + self.behind_m)


@dataclass(frozen=True)
class Relocalization:
    """The refined base pose and how far it moved from the guess."""

    pose: Pose2
    correction_m: float
    """Distance between the guess and the result, m."""
    correction_deg: float
    """Yaw difference between the guess and the result, deg."""
    inliers: float
    """Share of the scan's points within 1 cm of the map: of those the map's view could see, given
    its coverage (`ViewCoverage`), else of all."""


class Relocalizer:
    """Registers scans (base frame) to a map of earlier points (world frame)."""

    def _map(self, points: np.ndarray, voxel_m: float) -> VoxelHashMap:
        m = VoxelHashMap(voxel_m, 100.0, 20)
        m.update(voxel_down_sample(points, voxel_m), np.eye(4))
        return m

    def _align(self, scan: np.ndarray, voxel_map: VoxelHashMap, T: np.ndarray, max_distance_m: float) -> np.ndarray:
        T = self._registration.align_points_to_map(scan, voxel_map, T, max_distance_m, max_distance_m / 3)
        return T_world_base(_planar(T))  # stay on the floor

    def __init__(
        self,
        voxel_m: float = 0.01,
        coarse_voxel_m: float = 0.03,
        coarse_stages_m: tuple[float, ...] = (0.12, 0.05),
        fine_stages_m: tuple[float, ...] = (0.05, 0.02),
        iterations: int = 200,
        convergence: float = 1e-5,
        threads: int = 1,
        starts: tuple[tuple[float, float, float], ...] = tuple(
            (dx, dy, dyaw) for dx in (-0.05, 0.05) for dy in (-0.05, 0.05) for dyaw in (-5.0, 5.0)
        )
        + ((0.0, 0.0, 0.0),),
        min_inliers: float = 0.3,
        min_covered_inliers: float = 0.5,
        min_covered: float = 0.1,
    ) -> None:
        self.starts = starts
        self.min_inliers = min_inliers
        """Least share of all the scan's points on the map, where the map's coverage is unknown."""
        self.min_covered_inliers = min_covered_inliers
        """Least share on the map of the scan's points its view could see (a view from in front of
        the cell placed right: 0.8-0.9; a degree or 2 cm off: 0.5-0.8, 3 degrees: 0.1-0.45)."""
        self.min_covered = min_covered
        """Least share of the scan's points the map's view could see at all."""
        self.voxel_m = voxel_m
        self.coarse_voxel_m = coarse_voxel_m
        self.coarse_stages_m = coarse_stages_m
        self.fine_stages_m = fine_stages_m
        self._registration = Registration(iterations, convergence, threads)

    def relocalize(
        self,
        map_points_world: np.ndarray,
        scan_points_base: np.ndarray,
        guess: Pose2,
        movable: tuple[np.ndarray, np.ndarray] | None = None,
        coverage: ViewCoverage | None = None,
    ) -> Relocalization:
        """The base pose that puts the scan onto the map, starting from the odometry `guess`.

        With the `coverage` of the view the map was taken from, the scan is registered and judged by
        what that view could see of it (the share of that on the map); without, by all of it. Seen
        from beside the cell, the start view's objects show other faces: registered on all of the
        scan, those pull a side view 3-17 mm off, the same for every guess.

        `movable` is a world box (lo, hi) whose contents may have moved since the map was taken
        (the shelf cell): its points are left out of both clouds, the scan's placed at the guess.
        Then only the boards and the room are matched; they alias along the shelf's width, which
        the several starts and the inlier score resolve.
        """
        if len(map_points_world) < 100 or len(scan_points_base) < 100:
            raise PerceptionError(
                f"relocalisation: too few points (map {len(map_points_world)}, scan {len(scan_points_base)})"
            )
        # The ground constrains none of x, y, yaw and holds most points: leave it out.
        map_points = np.asarray(map_points_world, dtype=np.float64)
        scan = np.asarray(scan_points_base, dtype=np.float64)
        map_points = map_points[map_points[:, 2] > GROUND_CUT_M]
        scan = scan[scan[:, 2] > GROUND_CUT_M]
        if movable is not None:
            lo, hi = np.asarray(movable[0]), np.asarray(movable[1])
            map_points = map_points[~np.all((map_points > lo) & (map_points < hi), axis=1)]
            T0 = T_world_base(guess)
            scan_world = scan @ T0[:3, :3].T + T0[:3, 3]
            scan = scan[~np.all((scan_world > lo) & (scan_world < hi), axis=1)]
        coarse_map, coarse_scan = (
            self._map(map_points, self.coarse_voxel_m),
            voxel_down_sample(scan, self.coarse_voxel_m),
        )
        # ICP is local and a shelf aliases along its width: candidates are the guess itself and a
        # coarse alignment from it and from a few poses around it. The coarse point-to-point fits
        # slide along the boards when the two views see different parts of them (on h:
        # 12 cm from a guess 1 cm off), so every candidate is refined point-to-plane and the one
        # whose scan then lies best on the map wins (the guess on ties).
        candidates: list[Pose2] = [guess]
        for dx, dy, dyaw in self.starts:
            c, s = math.cos(guess.yaw_rad), math.sin(guess.yaw_rad)
            T = T_world_base(Pose2(guess.x_m + c * dx - s * dy, guess.y_m + s * dx + c * dy, guess.yaw_deg + dyaw))
            for max_distance in self.coarse_stages_m:
                T = self._align(coarse_scan, coarse_map, T, max_distance)
            p = _planar(T)
            if not any(_near(p, q, self.voxel_m) for q in candidates):
                candidates.append(p)
        fine_scan = voxel_down_sample(scan, self.voxel_m)
        target = PlaneTarget(voxel_down_sample(map_points, self.voxel_m), 3 * self.voxel_m)
        tree = cKDTree(map_points)
        best: tuple[float, Pose2] | None = None
        for p in candidates:
            for max_distance in self.fine_stages_m:
                T = T_world_base(p)
                part = fine_scan
                if coverage is not None:
                    seen = _seen(coverage, fine_scan, T)
                    part = fine_scan[seen] if seen.sum() >= 100 else fine_scan
                p = _planar(target.align(part, T, max_distance))
            score = _inliers(tree, fine_scan, T_world_base(p))
            if best is None or score > best[0] + 1e-9:
                best = (score, p)
        assert best is not None
        score, pose = best
        if coverage is not None:
            T = T_world_base(pose)
            seen = _seen(coverage, fine_scan, T)
            if seen.mean() < self.min_covered:
                raise PerceptionError(
                    f"relocalisation: only {seen.mean():.0%} of the scan is where the start view saw "
                    f"(need {self.min_covered:.0%})"
                )
            score = _inliers(tree, fine_scan[seen], T)
            if score < self.min_covered_inliers:
                raise PerceptionError(
                    f"relocalisation: only {score:.0%} of what the start view could see of the scan lies on it "
                    f"(need {self.min_covered_inliers:.0%})"
                )
        elif score < self.min_inliers:
            raise PerceptionError(
                f"relocalisation: only {score:.0%} of the scan lies on the previous view (need {self.min_inliers:.0%})"
            )
        dyaw = (pose.yaw_deg - guess.yaw_deg + 180.0) % 360.0 - 180.0
        return Relocalization(pose, math.hypot(pose.x_m - guess.x_m, pose.y_m - guess.y_m), abs(dyaw), score)


def _seen(coverage: ViewCoverage, scan_base: np.ndarray, T_world_base_: np.ndarray) -> np.ndarray:
    """Which scan points, placed by `T_world_base_`, the map's view could see."""
    return coverage.covers(scan_base @ T_world_base_[:3, :3].T + T_world_base_[:3, 3])


def _inliers(tree: cKDTree, scan_base: np.ndarray, T_world_base_: np.ndarray, within_m: float = 0.01) -> float:
    d, _ = tree.query(scan_base @ T_world_base_[:3, :3].T + T_world_base_[:3, 3], distance_upper_bound=within_m)
    return float(np.mean(np.isfinite(d)))


def _near(a: Pose2, b: Pose2, within_m: float, within_deg: float = 0.5) -> bool:
    return (
        math.hypot(a.x_m - b.x_m, a.y_m - b.y_m) < within_m
        and abs((a.yaw_deg - b.yaw_deg + 180.0) % 360.0 - 180.0) < within_deg
    )


def _planar(T: np.ndarray) -> Pose2:
    yaw = math.degrees(math.atan2(T[1, 0], T[0, 0]))
    return canonical_pose(T[0, 3], T[1, 3], yaw)
