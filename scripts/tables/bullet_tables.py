#!/usr/bin/env python3
"""Markdown tables for docs/journal/2026-12-12-39b35a0-bullet-quick-preset.md from the reports written by
scripts/bullet_results.sh.

Usage: scripts/tables/bullet_tables.py [runs directory]   (default runs/bullet)

Prints: stage averages A_k per method (mean +- std over seeds, or over evaluation sets for a single
run), the success matrix of each method's first seed, per-stage effort (env steps, interventions,
evaluation episodes, wall time), forward transfer (env steps to the success criterion, CIDER vs
single-task experts from scratch) and the ablations' final averages over their seeds. Only the standard library.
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


SHORT = {"socket_insertion": "socket", "toothbrush_hanging": "toothbrush", "phone_box_closing": "phone box",
         "connector_plugging": "connector", "safety_hook_coupling": "hook", "chip_tray_placement": "tray"}


def short(task):
    return SHORT.get(task, task)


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


def ranks(values):
    order = sorted(range(len(values)), key=lambda i: values[i])
    r = [0.0] * len(values)
    i = 0
    while i < len(order):  # ties share their mean rank
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for t in range(i, j + 1):
            r[order[t]] = (i + j) / 2
        i = j + 1
    return r


def spearman(x, y):
    rx, ry = ranks(x), ranks(y)
    mx, my = statistics.mean(rx), statistics.mean(ry)
    cov = sum((a - mx) * (b - my) for a, b in zip(rx, ry))
    return cov / (sum((a - mx) ** 2 for a in rx) * sum((b - my) ** 2 for b in ry)) ** 0.5


def drift_table(runs):
    """KL(policy || teacher) on each earlier task's archive after each stage, against the change
    of that task's success during the stage (runs whose reports record teacher_kl)."""
    runs = [r for r in runs if any("teacher_kl" in st for st in r["stages"])]
    if not runs:
        return
    tasks = runs[0]["tasks"]
    T = len(tasks)
    print(f"\n### Drift from the teacher and forgetting, CIDER (seeds {', '.join(str(r['seeds'][0]) for r in runs)})\n")
    print("Each cell: mean over seeds of KL(policy ‖ teacher) on the task's archive after the stage's training, "
          "and the change of the task's success during that stage, S[i][k] − S[i][k−1] (points).\n")
    print("| task \\ stage | " + " | ".join(str(k + 1) for k in range(1, T)) + " |")
    print("|---|" + "---|" * (T - 1))
    kl_all, change_all = [], []
    for i, t in enumerate(tasks[:-1]):
        cells = []
        for k in range(1, T):
            if i >= k:
                cells.append("")
                continue
            kls = [r["stages"][k]["teacher_kl"][i] for r in runs]
            changes = [100 * (r["success_matrix"]["mean"][i][k] - r["success_matrix"]["mean"][i][k - 1]) for r in runs]
            kl_all += kls
            change_all += changes
            cells.append(f"{statistics.mean(kls):.3f} / {statistics.mean(changes):+.0f}")
        print(f"| {t} | " + " | ".join(cells) + " |")
    if len(kl_all) > 2:
        print(f"\nSpearman rank correlation of KL with the change in success over all {len(kl_all)} (task, stage, seed) cells: "
              f"{spearman(kl_all, change_all):+.2f}")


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

    drift_table(by_method.get("cider", []))

    ablations = {}
    for k, r in reports.items():
        if k.startswith("ablation-"):
            ablations.setdefault(name(r), []).append(r)
    if ablations:
        print("\n### Ablations: final average (mean ± std over seeds) and the last stage's mean S per task (%)\n")
        print("| Run | Tasks (order) | Seeds | Final A_T | per seed | mean S[i][T] |")
        print("|---|---|---|---|---|---|")
        reference = {"cider (default, six tasks)": by_method.get("cider", [])}
        for label, runs in list(reference.items()) + list(ablations.items()):
            if not runs:
                continue
            finals = [r["final_average"] for r in runs]
            m, s = mean_std(finals) if len(runs) > 1 else (finals[0], runs[0]["stage_average_std"][-1])
            T_run = len(runs[0]["tasks"])
            last = [statistics.mean(r["success_matrix"]["mean"][i][T_run - 1] for r in runs) for i in range(T_run)]
            seeds = ", ".join(str(r["seeds"][0]) for r in runs)
            print(f"| {label} | {', '.join(short(t) for t in runs[0]['tasks'])} | {seeds} | {pct(m)} ± {pct(s)} | "
                  f"{' / '.join(pct(f) for f in finals)} | {', '.join(pct(x) for x in last)} |")

if __name__ == "__main__":
    main()
