"""docs/results.md from the benchmarks: each section is one benchmark's output, labelled with the
commit, the date and the command that measured it, so no number in it is older than its label.

Run: `.venv/bin/python benchmarks/results.py [--only visibility,motion] [--extra]` (`make bench`
runs all but the extra sections, about two hours on a 2-core machine; `--extra` adds the closed
loop in MuJoCo and on the random suite, hours more). `--only` measures some sections again and
keeps the others as they are in the file.
"""

from __future__ import annotations

import argparse
import datetime
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs/results.md"
PY = ".venv/bin/python"
TAMP = ".venv/bin/tamp"


@dataclass(frozen=True)
class Section:
    name: str
    title: str
    what: str
    """What the benchmark measures and how to read it (the output follows)."""
    commands: tuple[str, ...]
    extra: bool = False
    """Hours of machine time: measured only with `--extra` (or `--only`)."""
    markdown: bool = False
    """The commands print markdown (tables), embedded as it is rather than as a code block."""


SECTIONS = (
    Section(
        "visibility",
        "Visibility and reveal",
        "One view and its reveal evaluation per robot pose, medians over the nine scenes: as voxel arrays "
        "with shadows cached, as the search makes it (integer bitsets over the reveal band), with a cold "
        "cache, and building HT from the start view.",
        (f"{PY} benchmarks/visibility.py",),
    ),
    Section(
        "reveal-detector",
        "The reveal rule against perception's detector",
        "A target behind a bottle, moved sideways in 5 mm steps, three target sizes, every robot pose of "
        "scene h's cell: the footprint cells the planner's model sees above half the target's height, the "
        "renderer's target pixels, and in how many of three noisy renders perception recognised the target "
        "(partly seen rows only); then, per rule, the placements it counts revealed that the detector missed.",
        (f"{PY} benchmarks/reveal_detector.py",),
        markdown=True,
    ),
    Section(
        "shipped-scenes",
        "The nine shipped scenes",
        "Each shipped scene planned by each planner with the thesis's fixed action times (60 s limit): "
        "success, planning time, expected time to find the target, nodes expanded, branching factor.",
        (f"{PY} benchmarks/planner.py 60",),
    ),
    Section(
        "search",
        "Search planning, the thesis's evaluation (Table 5-2)",
        "Fixed action times, 10 seeded re-placements per scene (`jitter: 0.03`), a 30 s limit per trial, "
        "two trials in parallel, seeds 0 and 1, the thesis's reveal rule (one seen voxel, a perfect "
        "detector). Successes per scene and planner, median and 95th "
        "percentile planning time, median cost per generated node (`planning_time_s / nodes_generated` "
        "of each successful trial). The full tables and figures are written to `bench-out/`.",
        tuple(
            f"{TAMP} bench --planners proposed,greedy,astar --trials 10 --time-limit 30 --jobs 2 --seed {s} "
            f"--reveal-min-area 0 --out bench-out/seed{s}"
            for s in (0, 1)
        ),
    ),
    Section(
        "node-cost",
        "Where a generated node's time goes",
        "Every trial planned under a 300-expansion budget, so two commits make the same searches node for "
        "node; ms per generated node per scene, then cProfile's cumulative share of the search's time for "
        "trial 0 (the parts overlap). Trials 10-19 are draws no rule was tuned on.",
        (
            f"{PY} benchmarks/node_cost.py --trials 10 --budget 300 --profile",
            f"{PY} benchmarks/node_cost.py --trials 10 --budget 300 --first 10",
        ),
    ),
    Section(
        "motion",
        "Motion layer and motion-planned search",
        "Collision checks per second, arm and base planning times, then each shipped scene planned with "
        "motion-planned times (60 s limit) beside fixed times: time, expected time, nodes generated, the "
        "share of generated edges that needed a real motion plan.",
        (f"{PY} benchmarks/motion.py 60",),
    ),
    Section(
        "perception",
        "Perception accuracy",
        "Every scene from every candidate pose, sensor noise on (depth sigma 1.2 mm x z^2, disparity "
        "quantisation, grazing-angle dropouts), against the true scene.",
        (f"{PY} benchmarks/perception.py",),
    ),
    Section(
        "closed-loop",
        "Closed loop, kinematic simulator",
        "Every scene x 10 seeded re-placements (drawn again while the target could not be grasped even with "
        "the shelf cleared), sensor and execution noise on, the driver in its own process over loopback "
        "zenoh, robot times simulated; then draws 10-19, which no rule was tuned on. Each planning call is "
        "bounded by wall-clock time, so a second run differs by about a trial per scene.",
        (
            f"{PY} benchmarks/closed_loop.py --trials 10 --time-limit 20",
            f"{PY} benchmarks/closed_loop.py --trials 10 --first 10 --time-limit 20",
        ),
        markdown=True,
    ),
    Section(
        "closed-loop-random",
        "Closed loop, the generalisation suite",
        "50 random cells (30-70 cm wide, 25-50 cm deep, 28-45 cm high, floors at 0.85-1.00 m) with 3-8 objects of "
        "every shape class and a 3-5 cm target (`tamp.random_cells`), kinematic simulator, noise on. No rule was "
        "tuned on them.",
        (f"{PY} benchmarks/closed_loop.py --suite random --trials 50 --time-limit 20",),
        extra=True,
        markdown=True,
    ),
    Section(
        "closed-loop-physics",
        "Closed loop, MuJoCo",
        "The same draws with the driver's world in MuJoCo: a run succeeds only when the fingers hold the "
        "target off the floor at the end, nothing toppled and no arm or held-object contact exceeded 5 N.",
        (
            f"{PY} benchmarks/closed_loop.py --physics mujoco --trials 10 --time-limit 20",
            f"{PY} benchmarks/closed_loop.py --physics mujoco --trials 10 --first 10 --time-limit 20",
        ),
        extra=True,
        markdown=True,
    ),
)

_MARK = re.compile(r"^<!-- section: ([\w-]+) -->$", re.M)


def _commit() -> str:
    sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True)
    return sha.strip() + ("+local changes" if dirty.stdout.strip() else "")


def _measure(section: Section) -> str:
    """The section's text: its heading, what it measures, and each command's output under its label."""
    parts = [f"<!-- section: {section.name} -->", f"## {section.title}", "", section.what, ""]
    for command in section.commands:
        print(f"[results] {command}", file=sys.stderr, flush=True)
        r = subprocess.run(command, shell=True, cwd=ROOT, capture_output=True, text=True)
        day = datetime.date.today().isoformat()
        fence = [] if section.markdown else ["```"]
        parts += [
            f"`{command}` at commit {_commit()}, {day}, exit {r.returncode}:",
            "",
            *fence,
            r.stdout.rstrip(),
            *fence,
        ]
        if r.returncode != 0:
            parts += ["", "```", r.stderr.strip()[-2000:], "```"]
        parts.append("")
    return "\n".join(parts)


def _existing() -> dict[str, str]:
    if not OUT.is_file():
        return {}
    text = OUT.read_text()
    marks = list(_MARK.finditer(text))
    return {
        m.group(1): text[m.start() : marks[i + 1].start() if i + 1 < len(marks) else len(text)].rstrip()
        for i, m in enumerate(marks)
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="comma-separated section names to measure again")
    ap.add_argument("--extra", action="store_true", help="also the sections of hours: MuJoCo, the random suite")
    args = ap.parse_args()
    names = {s.name for s in SECTIONS}
    only = None if args.only is None else set(args.only.split(","))
    if only is not None and not only <= names:
        sys.exit(f"--only: unknown sections {', '.join(sorted(only - names))}; known: {', '.join(sorted(names))}")
    kept = _existing()
    body = []
    for s in SECTIONS:
        wanted = (only is None and (args.extra or not s.extra)) or (only is not None and s.name in only)
        if wanted:
            body.append(_measure(s))
        elif s.name in kept:
            body.append(kept[s.name])
    head = (
        "# Results\n\nEvery number of ario-tamp's benchmarks, each under the commit, date and command that "
        "measured it (`make bench` measures them all again; `benchmarks/results.py --only NAME` one section). "
        "The machine: 2 cores, 24 GiB; its speed is not steady from run to run, so compare numbers measured "
        "in one run.\n"
    )
    OUT.write_text(head + "\n" + "\n\n".join(body) + "\n")
    print(f"wrote {OUT}", file=sys.stderr)


if __name__ == "__main__":
    main()
