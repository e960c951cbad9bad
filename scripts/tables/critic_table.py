#!/usr/bin/env python3
"""The critics against the policy along its own episodes, per task, for run directories that keep
their learner (docs/journal/2026-12-21-8c9a210-paper-preset-claim-and-baselines.md, "Why Finetune + Replay
loses two tasks").

Usage: critic_table.py INSPECT_BIN RUN[,LEARNER[,TASKS]]...
For every task of every run: cider_inspect_policy --run RUN --stage K --learner LEARNER over 20
episodes, and from its last lines the successes, the critics' mean min-Q of the policy's and of
the operator's action over every step, and the mean discounted return that followed each step.
LEARNER defaults to RUN/learner (the learner after the run's last stage); TASKS, to the first TASKS
tasks only (e.g. 4 for a copy of the learner taken after stage 4).
"""
import json, os, re, subprocess, sys

if len(sys.argv) < 3:
    sys.exit(__doc__)
inspect, runs = sys.argv[1], sys.argv[2:]
LINE = re.compile(r"success (\d+) / (\d+)\ncritics over all (\d+) steps \(means\): min-Q of the policy's action (\S+), "
                  r"of the operator's (\S+); discounted return that followed (\S+)")
print("| run | task | success (of 20) | Q(s, policy) | Q(s, operator) | Q(s, policy) - Q(s, operator) | return that followed | Q(s, policy) - return |")
print("|---|---|---|---|---|---|---|---|")
for arg in runs:
    run, learner, count = (arg.split(',') + [None, None])[:3]
    learner = learner or os.path.join(run, 'learner')
    report = json.load(open(os.path.join(run, 'report.json')))
    tasks = report['tasks'][:int(count)] if count else report['tasks']
    name = os.path.basename(run.rstrip('/')) + ('' if learner == os.path.join(run, 'learner') else ', ' + learner)
    for k, task in enumerate(tasks):
        out = subprocess.run([inspect, '--run', run, '--stage', str(k), '--learner', learner, '--episodes', '20'],
                             capture_output=True, text=True, check=True).stdout
        m = LINE.search(out)
        if not m:
            sys.exit(f"{run} stage {k}: no summary in the output of {inspect}")
        wins, qp, qo, g = int(m.group(1)), float(m.group(4)), float(m.group(5)), float(m.group(6))
        print(f"| {name} ({report['method']}) | {task} | {wins} | {qp:.3f} | {qo:.3f} | {qp - qo:+.3f} | {g:.3f} | {qp - g:+.3f} |")
