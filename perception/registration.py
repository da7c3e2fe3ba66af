"""Object registration across views and pose estimation (thesis 4.4.1, 4.4.2).

Each object cloud gets keypoints (a voxel grid's points) with descriptors that join geometry
and colour: open3d's FPFH, unit-normalised, beside the neighbourhood's chromaticity and
brightness. D_F (4.17) is the mean descriptor distance over mutual nearest matches; the
dissimilarity of an observation to a database object (4.20) adds lambda times the distance of
the centroids; the one-to-one mapping of least total cost (4.21) comes from an assignment
solver, with a "no match" column per observation at `max_cost`. The target is revealed when
an observation maps to the target's entry. The pose of a registered observation is the SVD
of its matched keypoints (4.22), refined by ICP and projected onto the floor (x, y, yaw).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from perception.pointcloud import fpfh, icp, normals, voxel_down

KEYPOINT_VOXEL_M = 0.01
NORMAL_RADIUS_M = 0.02
FPFH_RADIUS_M = 0.05
COLOUR_WEIGHT = 2.0
"""Weight of the colour part against the unit FPFH part of a descriptor."""
POSITION_WEIGHT_PER_M = 2.0
"""lambda of (4.20), 1/m: 10 cm of centroid distance weigh like 0.2 of feature distance."""
MAX_COST = 0.9
"""An observation whose best dissimilarity exceeds this is a new object."""


@dataclass(frozen=True, eq=False)
class ObjectCloud:
    """One view of one object: keypoints (world frame) and their descriptors."""

    keypoints: np.ndarray
    """(k, 3) m."""
    descriptors: np.ndarray
    """(k, 36): 33 FPFH, 3 colour."""

    @property
    def centroid(self) -> np.ndarray:
        return self.keypoints.mean(axis=0)


@dataclass(frozen=True, eq=False)
class DatabaseObject:
    """OBJ_i of (4.19): an object's clouds from every view it was registered in."""

    id: str
    clouds: tuple[ObjectCloud, ...]

    def with_cloud(self, cloud: ObjectCloud, keep: int = 4) -> DatabaseObject:
        return DatabaseObject(self.id, (self.clouds + (cloud,))[-keep:])


def describe(points: np.ndarray, rgb: np.ndarray, camera_centre: np.ndarray) -> ObjectCloud:
    """Keypoints and geometry-and-colour descriptors of one object's points."""
    kp, col = voxel_down(points, rgb, KEYPOINT_VOXEL_M)
    n = normals(kp, NORMAL_RADIUS_M, towards=camera_centre)
    f = fpfh(kp, n, FPFH_RADIUS_M)
    f = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)
    # Colour of the neighbourhood (1.5 cm): chromaticity (illumination-tolerant) and brightness.
    tree = cKDTree(kp)
    neigh = tree.query_ball_point(kp, 0.015)
    mean = np.array([col[idx].mean(axis=0) for idx in neigh])
    s = np.maximum(mean.sum(axis=1, keepdims=True), 1e-9)
    colour = np.column_stack([mean[:, 0:1] / s, mean[:, 1:2] / s, s / 765.0])
    return ObjectCloud(kp, np.hstack([f, COLOUR_WEIGHT * colour]))


def mutual_matches(a: ObjectCloud, b: ObjectCloud) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index pairs (i in a, j in b) that are each other's nearest in descriptor space, and their distances."""
    d_ab, j = cKDTree(b.descriptors).query(a.descriptors)
    _, i_back = cKDTree(a.descriptors).query(b.descriptors)
    i = np.arange(len(a.descriptors))
    mutual = i_back[j] == i
    return i[mutual], j[mutual], d_ab[mutual]


def feature_dissimilarity(a: ObjectCloud, b: ObjectCloud) -> float:
    """D_F (4.17): mean descriptor distance over mutual matches (inf with fewer than 3)."""
    _, _, d = mutual_matches(a, b)
    return float(d.mean()) if len(d) >= 3 else math.inf


def dissimilarity(
    observation: ObjectCloud, obj: DatabaseObject, position_weight: float = POSITION_WEIGHT_PER_M
) -> float:
    """D of (4.20): the position cue plus the mean D_F over the object's clouds."""
    d_e = min(float(np.linalg.norm(observation.centroid[:2] - c.centroid[:2])) for c in obj.clouds)
    d_f = float(np.mean([feature_dissimilarity(observation, c) for c in obj.clouds]))
    return position_weight * d_e + d_f


def register(
    observations: list[ObjectCloud],
    database: list[DatabaseObject],
    max_cost: float = MAX_COST,
    position_weight: float = POSITION_WEIGHT_PER_M,
) -> list[int | None]:
    """The least-cost one-to-one mapping (4.21): for each observation, its database index or None."""
    if not observations:
        return []
    S, N = len(observations), len(database)
    cost = np.full((S, N + S), 1e6)
    for s, obs in enumerate(observations):
        for i, obj in enumerate(database):
            c = dissimilarity(obs, obj, position_weight)
            if math.isfinite(c) and c <= max_cost:
                cost[s, i] = c
        cost[s, N + s] = max_cost  # "no match": a new object or a ghost
    rows, cols = linear_sum_assignment(cost)
    mapping: list[int | None] = [None] * S
    for s, c in zip(rows, cols):
        mapping[s] = int(c) if c < N else None
    return mapping


def estimate_pose(observation: ObjectCloud, model: ObjectCloud) -> tuple[float, float, float, float]:
    """The planar motion (dx, dy, dyaw_deg) taking `model` onto `observation`, and ICP fitness.

    SVD of the mutually matched keypoints (4.22), refined by ICP; rotation about z only.
    """
    i, j, _ = mutual_matches(model, observation)
    if len(i) >= 3:
        T = _rigid_planar(model.keypoints[i], observation.keypoints[j])
    else:
        T = np.eye(4)
        T[:3, 3] = observation.centroid - model.centroid
        T[2, 3] = 0.0
    T, fitness, _ = icp(model.keypoints, observation.keypoints, T, 0.02)
    yaw = math.degrees(math.atan2(T[1, 0], T[0, 0]))
    return float(T[0, 3]), float(T[1, 3]), yaw, fitness


def _rigid_planar(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares rotation about z and translation with dst = R src + t (Kabsch in 2D)."""
    cs, cd = src[:, :2].mean(axis=0), dst[:, :2].mean(axis=0)
    H = (src[:, :2] - cs).T @ (dst[:, :2] - cd)
    U, _, Vt = np.linalg.svd(H)
    R = Vt.T @ U.T
    if np.linalg.det(R) < 0:
        Vt[1] *= -1
        R = Vt.T @ U.T
    T = np.eye(4)
    T[:2, :2] = R
    T[:2, 3] = cd - R @ cs
    return T
