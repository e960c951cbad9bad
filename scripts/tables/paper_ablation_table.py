#!/usr/bin/env python3
"""The paper-preset ablations of docs/results.md and docs/journal/2026-12-21-da3a834-paper-preset-ablations.md,
from the kept reports.

Usage: paper_ablation_table.py [docs/data]
Each ablation runs on a prefix of the paper's order (or on another order) from
docs/data/bullet-paper/abl-*-sS; its baseline is the preset's whole runs (paper-noent-r1-sS) read
after the same number of stages. Per row: S per task after the last stage (%, mean over the
seeds), the final average per seed and its mean ± std, and the drift from the teacher after the
last stage (the largest over the earlier tasks of the mean KL(policy || teacher) on the task's
archived states; mean over the seeds) and when the last stage's task first evaluated >= 90%. Then, for the ablation runs that trained the stages they
share with the baseline (the same settings, before the ablated one), whether those repeat the
baseline's evaluations exactly (the others start from a copy of a forward-KL run's state after
stage 1).
"""
import os, statistics as st, sys
import curve_stats
from curve_stats import holds
B = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data')
short = {'socket_insertion': 'socket', 'toothbrush_hanging': 'toothbrush', 'phone_box_closing': 'phone box',
         'connector_plugging': 'connector', 'safety_hook_coupling': 'safety hook', 'chip_tray_placement': 'chip tray'}
SEEDS = range(1, 4)  # the ablations' seeds; the baselines are read on the same seeds


def report(name):
    return curve_stats.report(B, name)


def after(r, k):
    """{task: S after stage k (1-based), %} for the first k tasks of report r."""
    m = r['success_matrix']['mean']
    return {r['tasks'][i]: 100 * m[i][k - 1] for i in range(k)}


def evaluations(r, first, last):
    """Stages first..last (1-based) of report r: their learning curves and success-matrix columns."""
    m = r['success_matrix']['mean']
    return [(r['stages'][j]['learning_curve'], [m[i][j] for i in range(j + 1)]) for j in range(first - 1, last)]


def row(label, cmd, runs, k):
    """runs: [(seed, report)]; prints one table row over the first k stages."""
    runs = [(s, r) for s, r in runs if r and r.get('completed_stages', 0) >= k]
    if not runs: return
    s_after = [after(r, k) for _, r in runs]
    tasks = list(s_after[0])
    finals = [st.mean(a.values()) for a in s_after]
    sd = ' ± %.1f' % st.stdev(finals) if len(finals) > 1 else ''
    per_task = ', '.join('%s %.0f' % (short[t], st.mean(a[t] for a in s_after)) for t in tasks)
    drift = st.mean(max(r['stages'][k - 1]['teacher_kl']) for _, r in runs)
    firsts = [holds(r['stages'][k - 1])['first'] for _, r in runs]
    first = ' / '.join('%.1fk' % (f / 1000) if f is not None else 'never' for f in firsts)
    print('| %s (`%s`) | %s | %.1f%s | %s | %s | %.2f | %s |' % (label, cmd, ','.join(str(s) for s, _ in runs), st.mean(finals), sd,
                                                             ' / '.join('%.1f' % f for f in finals), per_task, drift, first))


base = {s: report('paper-noent-r1-s%d' % s) for s in SEEDS}
P = 'cider_continual run --suite bullet --preset paper --method cider --seed S'
print('| ablation, setting | seeds | final average over the tasks run (%) | per seed | S per task after the last stage (%) | drift from the teacher after the last stage (nats) | last task: first evaluation >= 90% at (env steps, per seed) |')
print('|---|---|---|---|---|---|---|')
print('| **distillation loss (MSE worst), first two tasks** | | | | | | |')
row('reverse KL (the default): the preset\'s runs after stage 2', P, base.items(), 2)
for loss, label in [('forward_kl', 'forward KL'), ('nll', 'NLL'), ('mse', 'MSE')]:
    row(label, P + ' --order 0,1 --loss ' + loss, [(s, report('abl-loss-%s-s%d' % (loss, s))) for s in SEEDS], 2)
print('| **initialisation at task 4 (continue better), first four tasks** | | | | | | |')
row('continue (the default): the preset\'s runs after stage 4', P, base.items(), 4)
row('scratch', P + ' --order 0,1,2,3 --scratch-stage 4', [(s, report('abl-init-scratch-s%d' % s)) for s in SEEDS], 4)
orders = [('M3, M4, M5, M6, M1, M2', '2,3,4,5,0,1', 'abl-order-345612-s%d'), ('M1, M4, M2, M5, M3, M6', '0,3,1,4,2,5', 'abl-order-142536-s%d')]
if any(report(pattern % s) for _, _, pattern in orders for s in SEEDS):  # not run yet
    print('| **task order (insensitive), all six** | | | | | | |')
    row('M1, ..., M6 (the paper\'s): the preset\'s runs', P, base.items(), 6)
    for label, order, pattern in orders:
        row(label, P + ' --order ' + order, [(s, report(pattern % s)) for s in SEEDS], 6)

# The stages an ablation run trained itself and shares with the preset's run of its seed (the same
# settings before the ablated one): identical evaluations? (The other runs start from a copy of
# the forward-KL run's state after stage 1.)
print()
for pattern, first, last in [('abl-loss-forward_kl-s%d', 1, 1), ('abl-init-scratch-s%d', 2, 3)]:
    for s in SEEDS:
        r, b = report(pattern % s), base[s]
        if not r or not b: continue
        same = evaluations(r, first, last) == evaluations(b, first, last)
        print('%s: stages %d-%d %s the preset\'s run' % (pattern % s, first, last, 'repeat exactly' if same else 'DIFFER from'))
