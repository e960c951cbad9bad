#!/usr/bin/env python3
"""Per stage of whole CIDER runs on the paper preset: does the stage's own policy hold once it is good?

Usage: stage_holds_table.py [docs/data]
Cell per stage k: b/n = of the n periodic evaluations after the first >= 90% (20 episodes every
1000 env steps), b fell below 80% (the issue's part-1 criterion is b = 0), then the task's S right
after its stage (5 x 20 episodes). Last columns: the six stages together, and the final average.
"""
import os, sys
from curve_stats import holds, whole_run
B = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data')
RUNS = [('no early stop', 'paper-nostop', 'nostop.json'),
        ('best evaluation handed over', 'paper-best', 'best.json'),
        ('the same, no entropy term in the backup', 'paper-noent', 'best_noent.json'),
        ('the same at 1 distillation update per RL update', 'paper-noent-r1', 'best_noent.json --ratio 1')]
tasks = ['socket', 'toothbrush', 'phone box', 'connector', 'safety hook', 'chip tray']
print('| run (`--config`) | seed | ' + ' | '.join(tasks) + ' | all stages | final average |')
print('|---' * 10 + '|')
for name, prefix, config in RUNS:
    tb, tn = [0] * 6, [0] * 6
    for seed in range(1, 6):
        r = whole_run(B, '%s-s%d' % (prefix, seed))
        if not r: continue
        m, cells, b, n = r['success_matrix']['mean'], [], 0, 0
        for k, s in enumerate(r['stages']):
            h = holds(s)
            cells.append('%d/%d, %.0f' % (h['nbelow'], h['nafter'], 100 * m[k][k]) if h['first'] is not None else 'never >= 90, %.0f' % (100 * m[k][k]))
            tb[k], tn[k] = tb[k] + h['nbelow'], tn[k] + h['nafter']
            b, n = b + h['nbelow'], n + h['nafter']
        print('| %s (`%s`) | %d | %s | %d/%d | %.1f |' % (name, config, seed, ' | '.join(cells), b, n, 100 * r['final_average']))
    if sum(tn): print('| **%s, seeds together** | | %s | **%d/%d** | |' % (name, ' | '.join('%d/%d' % bn for bn in zip(tb, tn)), sum(tb), sum(tn)))
