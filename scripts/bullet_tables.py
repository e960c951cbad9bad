#!/usr/bin/env python3
"""Markdown tables for docs/results.md from the reports written by scripts/bullet_results.sh.

Usage: scripts/bullet_tables.py [runs directory]   (default runs/bullet)

Prints: stage averages A_k per method (mean +- std over seeds, or over evaluation sets for a single
run), the success matrix of each method's first seed, per-stage effort (env steps, interventions,
evaluation episodes, wall time), forward transfer (env steps to the success criterion, CIDER vs
single-task experts from scratch) and the ablations' final averages. Only the standard library.
"""
import json
import statistics
import sys
from pathlib import Path

CRITERION, STREAK = 0.9, 2  # TrainerConfig defaults: >= 90% in two consecutive evaluations


def load(d):
    f = d / "report.json"
    return json.loads(f.read_text()) if f.exists() else None


def name(r):
    return r.get("label") or r["method"]


def pct(x):
    return "" if x is None else f"{100 * x:.1f}"


def mean_std(values):
    if len(values) == 1:
        return values[0], 0.0
    return statistics.mean(values), statistics.stdev(values)


def stage_average_row(runs):
    """A_k, mean +- std over seeds (several runs) or the report's std over evaluation sets."""
    T = len(runs[0]["tasks"])
    cells = []
    for k in range(T):
        if len(runs) > 1:
            m, s = mean_std([r["stage_average"][k] for r in runs])
        else:
            m, s = runs[0]["stage_average"][k], runs[0]["stage_average_std"][k]
        cells.append(f"{pct(m)} ± {pct(s)}")
    return cells


def steps_to_criterion(curve):
    streak = 0
    for steps, success in zip(curve["env_steps"], curve["success"]):
        streak = streak + 1 if success >= CRITERION else 0
        if streak >= STREAK:
            return int(steps)
    return None


def main():
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/bullet")
    reports = {d.name: load(d) for d in sorted(root.iterdir()) if d.is_dir() and load(d)}
    main_runs = {k: v for k, v in reports.items() if not k.startswith("ablation-")}
    by_method = {}
    for k, r in main_runs.items():
        by_method.setdefault(name(r), []).append(r)

    tasks = next(iter(main_runs.values()))["tasks"]
    T = len(tasks)
    print("### Stage averages A_k (%)\n")
    print("| Method | Runs | " + " | ".join(f"Stage {k + 1}" for k in range(T)) + " |")
    print("|---|---|" + "---|" * T)
    for method, runs in by_method.items():
        spread = f"{len(runs)} seeds" if len(runs) > 1 else "1 (± over eval sets)"
        print(f"| {method} | {spread} | " + " | ".join(stage_average_row(runs)) + " |")

    print("\n### Success matrices S[i][k] (%), first seed of each method\n")
    for method, runs in by_method.items():
        r = runs[0]
        S = r["success_matrix"]["mean"]
        print(f"**{method}** (seed {r['seeds'][0]})\n")
        print("| task \\ after stage | " + " | ".join(str(k + 1) for k in range(T)) + " |")
        print("|---|" + "---|" * T)
        for i, t in enumerate(r["tasks"]):
            print(f"| {t} | " + " | ".join(pct(S[i][k]) for k in range(T)) + " |")
        print()

    print("### Effort per stage (first seed): env steps / interventions / evaluation episodes / wall s\n")
    print("| Method | " + " | ".join(tasks) + " | total wall s |")
    print("|---|" + "---|" * (T + 1))
    for method, runs in by_method.items():
        st = runs[0]["stages"]
        cells = [f"{s['env_steps']} / {s['interventions']} / {s['evaluation_episodes']} / {s['wall_time_s']:.0f}" for s in st]
        print(f"| {method} | " + " | ".join(cells + [""] * (T - len(cells))) + f" | {runs[0]['totals']['wall_time_s']:.0f} |")

    if "cider" in by_method and "experts" in by_method:
        print("\n### Forward transfer: env steps to the criterion (>= 90% in two consecutive evaluations)\n")
        print("| Task | CIDER (per seed) | Expert from scratch |")
        print("|---|---|---|")
        for k, t in enumerate(tasks):
            cider = [steps_to_criterion(r["stages"][k]["learning_curve"]) if k < len(r["stages"]) else None for r in by_method["cider"]]
            expert = steps_to_criterion(by_method["experts"][0]["stages"][k]["learning_curve"])
            fmt = lambda v: "not met" if v is None else str(v)
            print(f"| {t} | {', '.join(fmt(c) for c in cider)} | {fmt(expert)} |")

    ablations = {k: v for k, v in reports.items() if k.startswith("ablation-")}
    if ablations:
        print("\n### Ablations (seed 1): final average and the last stage's S per task (%)\n")
        print("| Run | Tasks (order) | Final A_T | S[i][T] |")
        print("|---|---|---|---|")
        for k, r in ablations.items():
            S = r["success_matrix"]["mean"]
            last = [pct(S[i][len(r["tasks"]) - 1]) for i in range(len(r["tasks"]))]
            print(f"| {name(r)} | {', '.join(r['tasks'])} | {pct(r['final_average'])} ± {pct(r['stage_average_std'][-1])} | {', '.join(last)} |")


if __name__ == "__main__":
    main()
