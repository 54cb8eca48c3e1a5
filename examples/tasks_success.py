"""How often `prvd run` succeeds at the tasks that need the wrist, `pour` and `insert`.

Runs `prvd run --task TASK --robot ROBOT --seed S` for every task, seed and arm (each run
generates its demonstrations, tracks them with the vision stage, learns the program, executes
it and scores it: the run folder's report.json), then prints one line per run and the success
count per task and arm. With the defaults (5 demos at 640x480, seeds 201-205, both arms) it
takes about 40 minutes on 2 cores.

    python examples/tasks_success.py --out runs/tasks_success
    python examples/tasks_success.py --tasks insert --robots ur5e --seeds 201 202 --demos 3
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import time
from pathlib import Path

import prvd  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from prvd.cli import main as prvd_main

# The measures each task's monitor reports (report.json's task_metrics) that the table shows.
COLUMNS = {
    "pour": (("balls_in_bowl", "beads in bowl", "{:.0f}/12"), ("cup_max_tilt_deg", "max tilt", "{:.0f} deg"),
             ("cup_upright", "upright", "{:.0f}")),
    "insert": (("insertion_depth_mm", "depth", "{:.1f} mm"), ("max_contact_force_n", "max force", "{:.1f} N"),
               ("peg_yaw_error_deg", "yaw error", "{:.1f} deg")),
}


def run_one(task: str, robot: str, seed: int, out: Path, demos: int, width: int, height: int) -> dict:
    """One `prvd run`; its report.json (with the exit status and wall time), or the error."""
    folder = out / f"{task}_{robot}_{seed}"
    args = ["run", "--task", task, "--robot", robot, "--seed", str(seed), "--demos", str(demos),
            "--width", str(width), "--height", str(height), "--out", str(folder), "--overwrite", "-q"]
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err):
        status = prvd_main(args)
    wall = time.perf_counter() - start
    report = folder / "report.json"
    if status == 2 or not report.is_file():
        lines = [line for line in err.getvalue().splitlines() if line.strip()]
        return {"status": status, "wall_s": wall, "error": lines[-1] if lines else f"exit {status}"}
    return dict(json.loads(report.read_text()), status=status, wall_s=wall)


def describe(task: str, result: dict) -> str:
    if "error" in result:
        message = result["error"]
        return message[message.find("pose"):][:170] if "pose" in message else message[:170]
    metrics = result["task_metrics"]
    cells = [f"{name} {fmt.format(metrics[key])}" for key, name, fmt in COLUMNS[task]]
    return ", ".join(cells) + f", collisions {result['collision_steps']}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=["pour", "insert"], help="tasks (default: pour insert)")
    parser.add_argument("--robots", nargs="+", default=["ur5e", "puma560"], help="arms (default: both)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[201, 202, 203, 204, 205],
                        help="seeds of the runs (default: 201-205)")
    parser.add_argument("--demos", type=int, default=5, help="demonstrations per run (default: 5)")
    parser.add_argument("--width", type=int, default=640, help="image width in px (default: 640)")
    parser.add_argument("--height", type=int, default=480, help="image height in px (default: 480)")
    parser.add_argument("--out", default="runs/tasks_success", help="folder of the run folders")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for task in args.tasks:
        for robot in args.robots:
            for seed in args.seeds:
                r = run_one(task, robot, seed, out, args.demos, args.width, args.height)
                results[(task, robot, seed)] = r
                verdict = "error" if "error" in r else ("success" if r["success"] else "FAILED")
                print(f"{task:6s} {robot:7s} seed {seed}: {verdict:7s} {describe(task, r)} "
                      f"({r['wall_s']:.0f} s)", flush=True)
    (out / "summary.json").write_text(json.dumps(
        [{"task": t, "robot": rb, "seed": s, **{k: v for k, v in r.items() if k in (
            "success", "task_metrics", "collision_steps", "error", "status", "wall_s")}}
         for (t, rb, s), r in results.items()], indent=2) + "\n")
    print()
    for task in args.tasks:
        for robot in args.robots:
            rs = [results[(task, robot, s)] for s in args.seeds]
            wins = sum(bool(r.get("success")) for r in rs)
            print(f"{task:6s} on {robot:7s}: {wins} of {len(rs)} seeds succeed")


if __name__ == "__main__":
    main()
