#!/usr/bin/env python3
"""The task-order tables of docs/results.md and docs/journal/2026-12-22-826aff8-orders-archive-targets.md:
per configuration and order, each seed's final average A_6 and worst task, their mean, how many
runs meet the paper's claim (A_6 >= 95% and no task below 90%), the mean success of a task at the
end of its own stage (S[k][k], learning) and the mean loss of the five earlier tasks from then to
the end (S[k][k] - S[k][6], forgetting); then each configuration against the one before it on
the runs (order, seed) both have. From the kept reports.

Usage: order_table.py [docs/data/bullet-quick]
A run directory is <tag>-<order>-s<seed> (tags below); <order> is the order's 1-based task
numbers, "paper" for the paper's (w128-10k-r3-s<seed> for the quick preset as it was).
"""
import json, os, statistics as st, sys

B = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data', 'bullet-quick')
ORDERS = [('paper', 'M1..M6 (the paper\'s)'), ('345612', 'M3, M4, M5, M6, M1, M2'), ('142536', 'M1, M4, M2, M5, M3, M6'),
          ('421365', 'M4, M2, M1, M3, M6, M5'), ('562341', 'M5, M6, M2, M3, M4, M1')]
TAGS = [('q-order', 'quick preset before 826aff8'), ('pe30', '+ archive.policy_episodes 30'),
        ('pe30a', '+ distill_targets_at_hand_over (the quick preset now)')]
SHORT = {'socket_insertion': 'socket', 'toothbrush_hanging': 'toothbrush', 'phone_box_closing': 'phone box',
         'connector_plugging': 'connector', 'safety_hook_coupling': 'hook', 'chip_tray_placement': 'tray'}


def run(d):
    f = os.path.join(B, d, 'report.json')
    if not os.path.isfile(f):
        return None
    r = json.load(open(f))
    m = r['success_matrix']['mean']
    n = len(m)
    if n < 6 or r.get('completed_stages', 6) < 6:
        return None
    last = [100 * m[i][n - 1] for i in range(n)]
    w = min(range(n), key=lambda i: last[i])
    own = st.mean(100 * m[i][i] for i in range(n))
    lost = st.mean(100 * (m[i][i] - m[i][n - 1]) for i in range(n - 1))
    return 100 * r['final_average'], last[w], SHORT.get(r['tasks'][w], r['tasks'][w]), own, lost


every = {}
print('| order | configuration | seed: final A_6 (worst task) | mean | meet the claim | S at own stage | forgetting |')
print('|---|---|---|---|---|---|---|')
for order, name in ORDERS:
    for tag, what in TAGS:
        dirs = [(s, (f'w128-10k-r3-s{s}' if (order, tag) == ('paper', 'q-order') else f'{tag}-{order}-s{s}')) for s in range(1, 6)]
        rs = [(s, run(d)) for s, d in dirs]
        rs = [(s, r) for s, r in rs if r]
        if not rs:
            continue
        for s, r in rs:
            every.setdefault(tag, {})[(order, s)] = r
        cells = ', '.join(f'{s}: {r[0]:.1f} ({r[2]} {r[1]:.0f})' for s, r in rs)
        finals = [r[0] for _, r in rs]
        meet = sum(1 for _, r in rs if r[0] >= 95 and r[1] >= 90)
        sd = f' ± {st.stdev(finals):.1f}' if len(finals) > 1 else ''
        own = st.mean(r[3] for _, r in rs)
        lost = st.mean(r[4] for _, r in rs)
        print(f'| {name} | {what} | {cells} | {st.mean(finals):.1f}{sd} | {meet}/{len(rs)} | {own:.1f} | {lost:.1f} |')

print()
print('| against | runs in common | final A_6 | meet the claim | S at own stage | forgetting |')
print('|---|---|---|---|---|---|')
for (a, _), (b, what) in zip(TAGS, TAGS[1:]):
    common = sorted(set(every.get(a, {})) & set(every.get(b, {})))
    if not common:
        continue
    x, y = every[a], every[b]
    mean = lambda d, j: st.mean(d[k][j] for k in common)
    meets = lambda d: sum(1 for k in common if d[k][0] >= 95 and d[k][1] >= 90)
    print(f'| {what} against {a} | {len(common)} | {mean(x, 0):.1f} -> {mean(y, 0):.1f} | {meets(x)} -> {meets(y)} | '
          f'{mean(x, 3):.1f} -> {mean(y, 3):.1f} | {mean(x, 4):.1f} -> {mean(y, 4):.1f} |')
