#!/usr/bin/env python3
"""The table of docs/journal/2026-12-21-8c9a210-paper-preset-claim-and-baselines.md "The encoder is not where
Replay forgets, and the critics do not pull it away" from the kept reports.

Usage: replay_stage_table.py [docs/data]
Every row but the whole run's is one stage of Finetune + Replay (paper preset) resumed from the
state its seed's paper-noent-replay-sS run had when that stage began, with one change or none:
  replay-stageK-ctl-sS   the preset as is (a control: does the resumed stage repeat the run's own?)
  replay-stageK-fix-sS   the encoder never updated in that stage (fixed_encoder.json: the critic's
                         gradient routed to the critic heads only)
  replay-stageK-own-sS   the actor's RL loss kept to the stage's own transitions and demonstrations
                         (actor_own.json: replay_to_actor false; the critics still see every task's)
Per row: the stage's new task's S and its evaluations' mean, then every earlier task's S after the
stage (%), beside what it was before the stage.
"""
import os, statistics as st, sys
from curve_stats import report

B = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data')
SHORT = ['socket', 'toothbrush', 'phone box', 'connector', 'safety hook', 'chip tray']
VARIANTS = [('the run itself', 'paper-noent-replay-s%d'),
            ('resumed, as is', 'replay-stage%d-ctl-s%d'),
            ('resumed, encoder frozen in the stage', 'replay-stage%d-fix-s%d'),
            ("resumed, the actor's RL loss on the stage's own task only", 'replay-stage%d-own-s%d')]


def row(r, k):
    """S (%) of every task 0..k after stage k (1-based k), and the mean of stage k's evaluations."""
    m = r['success_matrix']['mean']
    curve = r['stages'][k - 1]['learning_curve']['success'][1:]
    return [100 * m[i][k - 1] for i in range(k)], 100 * st.mean(curve)


print('| stage | seed | run | new task S | its evaluations: mean | ' + ' | '.join(SHORT[:5]) + ' |')
print('|---|---|---|---|---|' + '---|' * 5)
for k in (5, 6):
    for seed in range(1, 6):
        whole = report(B, VARIANTS[0][1] % seed)
        resumed = [(label, report(B, pattern % (k, seed))) for label, pattern in VARIANTS[1:]]
        resumed = [(label, r) for label, r in resumed if r and len(r['stages']) >= k]
        if not whole or not resumed: continue
        before = [100 * whole['success_matrix']['mean'][i][k - 2] for i in range(k - 1)]
        for label, r in [(VARIANTS[0][0], whole)] + resumed:
            s, mean = row(r, k)
            earlier = ['%.0f (%.0f)' % (s[i], before[i]) for i in range(k - 1)] + [''] * (5 - (k - 1))
            print('| %d (%s) | %d | %s | %.0f | %.0f | %s |' % (k, SHORT[k - 1], seed, label, s[k - 1], mean, ' | '.join(earlier)))
print()
print("(In brackets: the task's S before the stage, from the whole run.)")
