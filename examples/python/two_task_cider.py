#!/usr/bin/env python3
"""A two-task CIDER run from Python, with its success matrix plotted by matplotlib.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/two_task_cider.py --out runs/python-cider

The driver's quick preset (`cider_continual run --preset quick`): by default two PointReach tasks
with 64-wide networks and 2000 env steps per stage (seconds on one core); --suite bullet runs two
of the six Bullet tasks instead (128-wide networks, 10000 env steps per stage, about a minute a
stage on the project machine; --steps shortens them). The run
directory gets the driver's files (report.json, the SVG pictures, the learner, archives and
teacher cache) plus success_matrix.png; re-running with the same arguments resumes it.
"""

import argparse
import os
import sys

import numpy as np

import cider

def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", choices=["point_reach", "bullet"], default="point_reach", help="task family (default: %(default)s)")
    p.add_argument("--tasks", nargs=2, metavar="NAME",
                   help="the two tasks, in order (default: reach0 reach1, or socket_insertion phone_box_closing)")
    p.add_argument("--steps", type=int, help="env steps per stage (default: the quick preset's)")
    p.add_argument("--seed", type=int, default=1, help="run seed (default: %(default)s)")
    p.add_argument("--out", default="runs/python-cider", help="run directory (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return p.parse_args()


def make_tasks(suite, names):
    if suite == "point_reach":
        names = names or ["reach0", "reach1"]
        known = cider.point_reach.tasks(num_tasks=2)
        for n in names:
            if n not in known:
                sys.exit(f"unknown PointReach task '{n}' (known: {', '.join(known)})")
        return [cider.point_reach.make(known.index(n), num_tasks=2) for n in names]
    if not cider.bullet.available:
        sys.exit("this build of cider has no Bullet")
    return [cider.bullet.make(n) for n in names or ["socket_insertion", "phone_box_closing"]]


def plot_success_matrix(matrix, names, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    shown = np.ma.masked_invalid(100 * matrix)
    image = ax.imshow(shown, vmin=0, vmax=100, cmap="viridis")
    for i in range(len(names)):
        for k in range(len(names)):
            if not np.isnan(matrix[i, k]):
                ax.text(k, i, f"{100 * matrix[i, k]:.0f}", ha="center", va="center", color="white" if matrix[i, k] < 0.6 else "black")
    ax.set_xticks(range(len(names)), [f"after {k + 1}" for k in range(len(names))])
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("stage")
    ax.set_title("CIDER success (%)")
    fig.colorbar(image, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    args = parse_args()
    tasks = make_tasks(args.suite, args.tasks)
    config = {"trainer": {"max_env_steps": args.steps}} if args.steps else None
    loop = cider.Continual(tasks, preset="quick", config=config, seed=args.seed, run_dir=args.out, verbose=not args.quiet)
    loop.run()
    loop.write_report(args.out)
    matrix = loop.success_matrix()
    names = [t.name for t in tasks]
    for i, name in enumerate(names):
        print(f"{name:>20}: " + "  ".join("   -" if np.isnan(v) else f"{100 * v:4.0f}" for v in matrix[i]))
    print(f"final average {100 * loop.report()['final_average']:.1f}%")
    png = os.path.join(args.out, "success_matrix.png")
    try:
        plot_success_matrix(matrix, names, png)
    except ImportError:
        sys.exit("matplotlib is missing (Debian: apt-get install python3-matplotlib); report.json and the SVGs are in " + args.out)
    print("written: " + png + " and " + os.path.join(args.out, "report.json"))


if __name__ == "__main__":
    main()
