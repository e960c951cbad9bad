#!/usr/bin/env python3
"""The chip-tray stage table of docs/journal/2026-12-20-79a563b-best-evaluation-stage6.md ("The chip-tray stage from
one state") from the kept reports.

Usage: stage6_table.py [docs/data]
Every row is the sixth stage of a CIDER run on the paper preset (no early stop, the best
evaluation handed over), run from the state its seed's paper-best-sS run had after stage 5 with
one change; the variants from "no entropy term in any stage" on from the state of its
paper-noent-sS run (no entropy term in the backup) instead. Per row: the stage's evaluations (20 episodes every 1000 env steps, without the one
at step 0): their mean, the mean of the last ten (the stage's last 10k env steps: where the policy
settles), the first >= 90%, the lowest after it and how many after it fell below 80%; the chip tray's S after the stage, the five earlier tasks' S, the largest drift from the
teacher on the earlier archives and the final average.
"""
import os, statistics as st, sys
from curve_stats import holds, whole_run
B = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data')
VARIANTS = [('none (the run itself)', 'paper-best', 'best.json'),
            ('`entropy_backup: false` in stage 6', 'stage6-noent', 'best_noent.json'),
            ('operator hands back within 30 mm', 'stage6-op', 'best_op.json'),
            ('no distillation in stage 6', 'stage6-ratio0', 'best.json --ratio 0'),
            ('no entropy term in any stage (the run itself)', 'paper-noent', 'best_noent.json'),
            ('no entropy term in stages 1-5, the term in stage 6', 'stage6-term', 'best.json'),
            ('no entropy term in any stage, target entropy -5 in stage 6', 'stage6-tent5', 'best_noent_tent5.json'),
            ('no entropy term in any stage, no distillation in stage 6', 'stage6-r0', 'best_noent.json --ratio 0'),
            ('no entropy term in any stage, 1 distillation update per RL update in stage 6', 'stage6-r1', 'best_noent.json --ratio 1'),
            ('no entropy term in any stage, 2 distillation updates per RL update in stage 6', 'stage6-r2', 'best_noent.json --ratio 2'),
            ('no entropy term in any stage, distillation kept out of the encoder in stage 6', 'stage6-frozen', 'best_noent.json --routing frozen'),
            ('no entropy term in any stage, 1 distillation update per RL update, forward KL in stage 6', 'stage6-loss-forward_kl', 'best_noent.json --ratio 1 --loss forward_kl'),
            ('no entropy term in any stage, 1 distillation update per RL update, NLL in stage 6', 'stage6-loss-nll', 'best_noent.json --ratio 1 --loss nll'),
            ('no entropy term in any stage, 1 distillation update per RL update, MSE in stage 6', 'stage6-loss-mse', 'best_noent.json --ratio 1 --loss mse')]
def stats(d):
    r = whole_run(B, d)
    if not r: return None
    s = r['stages'][5]
    h = holds(s)
    m = r['success_matrix']['mean']
    last = s['learning_curve']['success'][-10:]
    return dict(mean=h['mean'], last=100 * st.mean(last), first='%.0f' % h['first'] if h['first'] is not None else '-',
                low='%.0f' % h['low'] if h['low'] is not None else '-', below='%d of %d' % (h['nbelow'], h['nafter']),
                nbelow=h['nbelow'], nafter=h['nafter'], tray=100 * m[5][5],
                earlier=' / '.join('%.0f' % (100 * m[i][5]) for i in range(5)), kl=max(s.get('teacher_kl', [float('nan')])),
                final=100 * r['final_average'])
print('| change in stage 6 (`--config`) | seed | evaluations: mean | last ten: mean | first >= 90% at | lowest after it | below 80% after it | chip tray S | earlier five S | max drift (nats) | final average |')
print('|---|---|---|---|---|---|---|---|---|---|---|')
for name, prefix, config in VARIANTS:
    got = []
    for seed in range(1, 6):
        r = stats('%s-s%d' % (prefix, seed))
        if not r: continue
        got.append(r)
        print('| %s (`%s`) | %d | %.1f | %.1f | %s | %s | %s | %.0f | %s | %.2f | %.1f |' % (name, config, seed, r['mean'], r['last'], r['first'], r['low'],
              r['below'], r['tray'], r['earlier'], r['kl'], r['final']))
    if len(got) > 1:
        print('| **%s, seeds together** | | **%.1f** | **%.1f** | | | %d of %d | %.1f | | | %.1f |' % (name, st.mean(g['mean'] for g in got), st.mean(g['last'] for g in got),
              sum(g['nbelow'] for g in got), sum(g['nafter'] for g in got), st.mean(g['tray'] for g in got), st.mean(g['final'] for g in got)))
