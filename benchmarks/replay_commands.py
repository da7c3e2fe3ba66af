"""A closed-loop benchmark run's driver commands, executed again in the simulator it ran in: the
same draw, the same seed, the commands in the recorded order, so the physics comes out as it did.
After each command it says what newly lies over and which contacts pressed above the threshold;
with `--tilt` also every object leaning more than a degree and how high its bottom stands.

`--release-width M`: let go of a placed object with the fingers M apart instead of as recorded
(a what-if: nothing checks that the wider fingers fit on the way out but MuJoCo's contacts).

Run: `.venv/bin/python benchmarks/replay_commands.py DIR/h-19.mcap [--physics mujoco] [--tilt]`,
for a recording of `benchmarks/closed_loop.py --record DIR` (its file name gives scene and draw).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bridge.recording import read_log  # noqa: E402
from bridge.sim_driver import make_world  # noqa: E402
from motion.feasible_times import graspable_when_cleared  # noqa: E402
from tamp.benchmark import redraw_until  # noqa: E402
from tamp.world import load_scene  # noqa: E402


def _leaning(world) -> dict[str, tuple[float, float]]:
    """Objects leaning over a degree: (tilt, deg; bottom above the floor, mm). MuJoCo only."""
    out = {}
    for oid, body in world._object_body.items():
        cos = max(-1.0, min(1.0, float(world.data.xmat[body].reshape(3, 3)[2, 2])))
        tilt = math.degrees(math.acos(cos))
        if tilt > 1.0:
            out[oid] = (round(tilt, 1), round(world.height_m(oid) * 1000, 1))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("log", type=Path)
    ap.add_argument("--physics", default="mujoco", choices=("mujoco", "kinematic"))
    ap.add_argument("--tilt", action="store_true", help="print every leaning object after each command (MuJoCo)")
    ap.add_argument("--release-width", type=float, default=None, help="let go of placed objects this wide, m")
    args = ap.parse_args()
    name, trial = args.log.stem.rsplit("-", 1)
    # As `benchmarks/closed_loop.py: run_trial` draws it and starts its driver (seed = the draw).
    scene = redraw_until(load_scene(ROOT / f"configs/scenes/{name}.yaml"), int(trial), 0, graspable_when_cleared)
    world = make_world(scene, args.physics, int(trial))
    log = read_log(args.log)
    messages = sorted(
        (
            (m.log_time_ns, topic, log.decode(m))
            for topic in ("/tamp/commands", "/tamp/events")
            for m in log.topic(topic)
        ),
        key=lambda row: row[0],
    )
    lying, pressed = set(), 0
    for stamp_ns, topic, msg in messages:
        t = f"{stamp_ns / 1e9:7.2f}"
        if topic == "/tamp/events":
            print(f"{t}   event: {msg['text'][:160]}")
            continue
        key, request = msg["key"].split("/", 2)[-1], msg["request"]
        # The driver's own order of calls (bridge/sim_driver.py), random draws included.
        if key == "base/goto":
            world.goto([tuple(p) for p in request["path"]])
            what = "base goto"
        elif key == "arm/execute":
            world.execute([(p["q"], p["t"]) for p in request["points"]], request.get("motion", ""))
            world.wrist_cloud()
            what = f"arm: {request.get('motion', '')}"
        elif key == "gripper/command":
            width = request["width_m"]
            if args.release_width is not None and world.held is not None and width > 0:
                width = args.release_width
            world.gripper(width)
            what = f"gripper to {width * 1000:.0f} mm"
        elif key == "head/capture":
            world.head_cloud()
            what = "capture"
        else:
            continue
        new = sorted(set(world.toppled) - lying)
        if new or len(world.collisions) > pressed:
            print(f"{t} {what}: lying over {new}, pressed {world.collisions[pressed:]}")
            lying |= set(new)
            pressed = len(world.collisions)
        elif args.tilt and args.physics == "mujoco" and _leaning(world):
            print(f"{t} {what}: leaning (deg, bottom mm) {_leaning(world)}")
    print(f"end: held {world.held}, lying over {sorted(world.toppled)}")


if __name__ == "__main__":
    main()
