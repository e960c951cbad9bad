#!/usr/bin/env python3
"""The single-task tables of docs/results.md and docs/journal/ from run directories <variant>-s<seed>/report.json.

Usage: single_task_table.py DIR [--from-criterion] [--late STEPS] [--seeds 1,2,...] [--every STEPS[:OFFSET]] [label=prefix ...]
(default variants: the ones single_task_results.sh runs)
Per task: the deterministic success S on the 5 x 20 evaluation sets per seed (%), then (a, b):
a = runs at >= 95%, b = runs that, once an evaluation reached >= 90%, never evaluated below 80%.
With --from-criterion, b counts from the stage criterion instead (two evaluations in a row at >= 90%).
With --seeds, only those seeds' runs (to pair variants run on fewer seeds).
With --every STEPS[:OFFSET], b sees only the first evaluation at or after each OFFSET + k * STEPS env
steps (as if the runs had evaluated every STEPS steps: 3000 is the quick preset's interval).
With --late STEPS, a line per variant after the table: of the evaluations at >= STEPS env steps, how
many fell below 90%, and the env steps of the last evaluation below 90% in any run."""
import glob, json, os, re, sys
from curve_stats import first_good, thinned

TASKS = ['socket_insertion', 'toothbrush_hanging', 'phone_box_closing', 'connector_plugging',
         'safety_hook_coupling', 'chip_tray_placement']
DEFAULT = ['RLPD as in the paper=base', 'gamma 0.99=g99', 'bc_weight 0.1=bc01', 'bc_weight 1 (default)=bc1',
           'chip tray alone, bc_weight 1=tray-expbc']


def runs(root, prefix, seeds=None):
    out = []
    for d in sorted(glob.glob(os.path.join(root, prefix + '-s*'))):
        m = re.search(r'-s(\d+)$', d)
        if m and os.path.exists(d + '/report.json') and (seeds is None or int(m.group(1)) in seeds):
            out.append(json.load(open(d + '/report.json')))
    return out


def cell(reports, task, in_a_row, every):  # every: None or (steps, offset)
    rates, good, stable = [], 0, 0
    for r in reports:
        if task not in r['tasks'] or r['tasks'].index(task) >= len(r['stages']):
            continue
        i = r['tasks'].index(task)
        s = r['success_matrix']['mean'][i][i]
        rates.append('%d' % round(100 * s))
        good += s >= 0.95
        stage = thinned(r['stages'][i], *every) if every else r['stages'][i]
        curve, first = first_good(stage, in_a_row)
        stable += first is not None and min(curve[first:]) >= 0.8
    return rates, good, stable


def late_dips(reports, steps):
    """Of every stage's evaluations at >= steps env steps: how many, how many below 90%; and the env
    steps of the last evaluation below 90% in any stage."""
    n, below, last = 0, 0, 0
    for r in reports:
        for stage in r['stages']:
            c = stage['learning_curve']
            pairs = list(zip(c['env_steps'], c['success']))
            n += sum(x >= steps for x, _ in pairs)
            below += sum(x >= steps and v < 0.9 for x, v in pairs)
            last = max([last] + [x for x, v in pairs if v < 0.9])
    return n, below, last


def main():
    args = sys.argv[1:]
    in_a_row = 2 if '--from-criterion' in args else 1
    args = [a for a in args if a != '--from-criterion']
    late = None
    if '--late' in args:
        i = args.index('--late'); late = float(args[i + 1]); del args[i:i + 2]
    seeds = None
    if '--seeds' in args:
        i = args.index('--seeds'); seeds = {int(x) for x in args[i + 1].split(',')}; del args[i:i + 2]
    every = None
    if '--every' in args:
        i = args.index('--every'); every = tuple(float(v) for v in (args[i + 1] + ':0').split(':')[:2]); del args[i:i + 2]
    root = args[0] if args else '.'
    print('| variant | runs | ' + ' | '.join(TASKS) + ' | >= 95% | holds |')
    print('|' + '---|' * (len(TASKS) + 4))
    notes = []
    for arg in args[1:] or DEFAULT:
        label, prefix = arg.split('=', 1)
        reports = runs(root, prefix, seeds)
        cells, good, stable, n = [], 0, 0, 0
        for t in TASKS:
            rates, g, s = cell(reports, t, in_a_row, every)
            cells.append('%s (%d, %d)' % (' / '.join(rates), g, s) if rates else '')
            good, stable, n = good + g, stable + s, n + len(rates)
        print('| %s | %d | %s | %d / %d | %d / %d |' % (label, len(reports), ' | '.join(cells), good, n, stable, n))
        if late is not None:
            total, below, last = late_dips(reports, late)
            notes.append('%s: %d of %d evaluations at >= %d env steps below 90%%; the last below 90%% at %d env steps'
                         % (label, below, total, late, last))
    for line in notes:
        print(line)


if __name__ == '__main__':
    main()
