#!/usr/bin/env python3
"""The policy-averaging table of docs/journal/2026-12-18-19361b3-no-early-stop-polyak.md from the kept reports.

Usage: policy_average_table.py [docs/data]
Per run: the chip tray's stage (the only stage of a single-task run, the sixth of a CIDER run):
its S after the run (%), the first evaluation at >= 90%, the lowest evaluation after it, how many
later evaluations fell below 80%, and the run's final average.
"""
import json, os, sys
B = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data')
def row(name, d, stage):
    r = json.load(open(os.path.join(B, 'bullet-paper', d, 'report.json')))
    curve = r['stages'][stage]['learning_curve']
    c, steps = curve['success'], curve['env_steps']
    first = next((i for i, v in enumerate(c) if v >= 0.9), None)
    after = c[first + 1:] if first is not None else []
    m = r['success_matrix']['mean']
    tray = 100 * m[len(m) - 1][len(m[0]) - 1]
    print('| %s | %s | %.0f | %s | %s | %d of %d | %.1f |' % (name, d, tray, '%.0f' % steps[first] if first is not None else '-',
          '%.0f' % (100 * min(after)) if after else '-', sum(v < 0.8 for v in after), len(after), 100 * r['final_average']))
print('| run | directory | chip tray S | first eval >= 90% at | lowest eval after it | evals after it below 80% | final average |')
print('|---|---|---|---|---|---|---|')
row('chip tray alone, trained policy', 'tray-paper-base-s1', 0)
row('chip tray alone, Polyak average 0.001', 'tray-paper-avg-s1', 0)
row('CIDER seed 3, stage 6, trained policy', 'paper-nostop-s3', 5)
row('CIDER seed 3, stage 6, Polyak average 0.001', 'paper-avg6-s3', 5)
row('CIDER seed 1, stage 6, trained policy', 'paper-nostop-s1', 5)
row('CIDER seed 2, stage 6, trained policy', 'paper-nostop-s2', 5)
for seed in range(1, 6):  # the full runs with averaging, as far as they got
    d = 'paper-avg-s%d' % seed
    f = os.path.join(B, 'bullet-paper', d, 'report.json')
    if os.path.isfile(f) and json.load(open(f)).get('completed_stages', 0) >= 6:
        row('CIDER seed %d, whole run with Polyak average 0.001' % seed, d, 5)
