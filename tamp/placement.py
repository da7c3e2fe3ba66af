"""Random re-placement of a scene's objects for benchmark trials (thesis 5.2).

Objects keep their shapes; poses are drawn so that every pair is at least `gap[0]` apart,
every object has a neighbour within `gap[1]` (or, with `jitter`, each object stays within
that distance of its pose in the file), every object is at least partly visible from
the start pose, and (with `target_hidden`) the target stands at a possible hidden pose at
least `gap[0]` from every object.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np

from tamp.errors import TampError
from tamp.footprint_distance import footprint_distance
from tamp.geometry import Pose2, canonical_pose, distinct_yaws_deg
from tamp.problem import build_problem
from tamp.world import Placement, Scene, SceneObject, Target, inside_workspace


class PlacementFailed(TampError):
    """No placement satisfying the scene's placement rules was found within the tries."""


def random_placement(scene: Scene, rng: np.random.Generator, max_tries: int = 500) -> Scene:
    """A new scene with the same objects re-placed by the scene's placement rules."""
    rules = scene.placement or Placement()
    gap_lo, gap_hi = rules.gap_m
    ws = scene.workspace
    step = scene.robot.planning.yaw_step_deg
    refused: Counter[str] = Counter()
    for _ in range(max_tries):
        placed: list[SceneObject] = []
        for obj in scene.objects:
            yaws = distinct_yaws_deg(obj.shape, step)
            for _attempt in range(200):
                if rules.jitter_m > 0:
                    x = obj.pose.x_m + rng.uniform(-rules.jitter_m, rules.jitter_m)
                    y = obj.pose.y_m + rng.uniform(-rules.jitter_m, rules.jitter_m)
                elif not placed:
                    x = rng.uniform(ws.min_m[0], ws.max_m[0])
                    y = rng.uniform(ws.min_m[1], ws.max_m[1])
                else:
                    anchor = placed[int(rng.integers(len(placed)))]  # next to one already placed
                    ang = rng.uniform(0, 2 * math.pi)
                    dist = anchor.shape.bounding_radius_m + obj.shape.bounding_radius_m + rng.uniform(gap_lo, gap_hi)
                    x = anchor.pose.x_m + dist * math.cos(ang)
                    y = anchor.pose.y_m + dist * math.sin(ang)
                yaw = float(yaws[int(rng.integers(len(yaws)))])
                cand = SceneObject(obj.id, obj.shape, canonical_pose(x, y, yaw))
                if not inside_workspace(scene.workspace, cand.shape, cand.pose):
                    continue
                dists = [footprint_distance(cand.shape, cand.pose, p.shape, p.pose) for p in placed]
                if dists and (min(dists) < gap_lo or (rules.jitter_m == 0 and min(dists) > gap_hi)):
                    continue
                placed.append(cand)
                break
            else:
                break
        if len(placed) != len(scene.objects):
            refused["not every object fits inside the cell with the gap rule"] += 1
            continue
        candidate = dataclasses.replace(scene, objects=tuple(placed), target=Target(scene.target.shape, None))
        problem = build_problem(candidate)
        objs = problem.objects()
        if not all(problem.visibility.object_seen(problem.robot_poses.start, objs, i) for i in range(len(objs))):
            refused["an object is out of the start view"] += 1
            continue
        if problem.hidden.n == 0:
            refused["no place is hidden from the start view"] += 1
            continue
        if not rules.target_hidden:
            return dataclasses.replace(candidate, target=scene.target)
        ok = [
            i
            for i in range(problem.hidden.n)
            if all(
                footprint_distance(scene.target.shape, problem.hidden.pose(i), o.shape, o.pose) >= gap_lo
                for o in placed
            )
        ]
        if not ok:
            refused["no hidden place keeps the gap to every object"] += 1
            continue
        pose: Pose2 = problem.hidden.pose(ok[int(rng.integers(len(ok)))])
        return dataclasses.replace(
            candidate, target=Target(scene.target.shape, canonical_pose(pose.x_m, pose.y_m, pose.yaw_deg))
        )
    reasons = ", ".join(f"{why} ({n})" for why, n in refused.most_common())
    raise PlacementFailed(f"scene {scene.name!r}: no placement found in {max_tries} tries: {reasons}")
