#!/usr/bin/env python3
"""The whole-run tables of docs/results.md and of the paper-preset pages of docs/journal/ (from
docs/journal/2026-12-17-7b3e924-paper-preset.md on), from the kept reports.

Usage: bullet_paper_table.py [docs/data] [--match TEXT]
(The "quick preset" rows before the last three are the 64-wide preset that --preset quick was
until 2026-12-22; --config quick_before.json repeats it.)
--match keeps the rows whose name matches the regular expression TEXT (the first table of
docs/journal/2026-12-21-8c9a210-paper-preset-claim-and-baselines.md: "as now|before the ninth").
Per run: S after the last stage per task (%), A_5, the final average A_6 and the worst task;
per row with several seeds, their means (the final average with its standard deviation).
"""
import json, os, re, statistics as st, sys
args = sys.argv[1:]
match = ''
if '--match' in args:
    i = args.index('--match'); match = args[i + 1]; del args[i:i + 2]
B = args[0] if args else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data')
tasks = ['socket', 'toothbrush', 'phone box', 'connector', 'safety hook', 'chip tray']
def load(d):
    f = os.path.join(B, d, 'report.json')
    if not os.path.isfile(f): return None
    r = json.load(open(f)); m = r['success_matrix']['mean']; n = len(m)
    if n < 6 or r.get('completed_stages', 6) < 6: return None
    last = [100 * m[i][n - 1] for i in range(n)]
    return dict(final=100 * r['final_average'], last=last, worst=min(last), a5=100 * st.mean(m[i][4] for i in range(5)))
def rows(name, cmd, dirs, per_seed=True):
    if not re.search(match, name): return
    rs = [(d, load(d)) for d in dirs]
    rs = [(d, r) for d, r in rs if r]
    if not rs: return
    seeds = ','.join(d.rsplit('-s', 1)[1] for d, _ in rs)
    if per_seed:
        for d, r in rs:
            print('| %s, seed %s | %s | %.1f | %.1f | %.0f |' % (name, d.rsplit('-s', 1)[1], ' | '.join('%.0f' % x for x in r['last']), r['a5'], r['final'], r['worst']))
    f = [r['final'] for _, r in rs]
    per = [st.mean(r['last'][i] for _, r in rs) for i in range(6)]
    sd = ' ± %.1f' % st.stdev(f) if len(f) > 1 else ''
    label = '**%s, seeds %s**' % (name, seeds) if len(f) > 1 else '%s, seed %s' % (name, seeds)
    if len(f) > 1 or not per_seed:
        print('| %s (`%s`) | %s | %.1f | **%.1f%s** | %.1f |' % (label, cmd, ' | '.join('%.1f' % x for x in per), st.mean(r['a5'] for _, r in rs), st.mean(f), sd, st.mean(r['worst'] for _, r in rs)))
print('| run | ' + ' | '.join(tasks) + ' | A_5 | final A_6 | worst task |')
print('|---' * 10 + '|')
rows('CIDER, paper preset before the ninth session (early stop, 4 distillation updates per RL update, entropy term)', '--method cider --preset paper --config paper_before.json', ['bullet-paper/paper-cider-s%d' % s for s in range(1, 6)])
rows('CIDER, paper preset, no early stop', '--method cider --preset paper --config before_nostop.json', ['bullet-paper/paper-nostop-s%d' % s for s in range(1, 6)])
rows('CIDER, paper preset, no early stop, Polyak average 0.001', '--method cider --preset paper --config before_avg.json', ['bullet-paper/paper-avg-s%d' % s for s in range(1, 6)])
rows('CIDER, paper preset, no early stop, best evaluation handed over', '--method cider --preset paper --config before_best.json', ['bullet-paper/paper-best-s%d' % s for s in range(1, 6)])
rows('CIDER, paper preset, no early stop, best evaluation handed over, no entropy term in the backup', '--method cider --preset paper --config before_best_noent.json', ['bullet-paper/paper-noent-s%d' % s for s in range(1, 6)])
rows('CIDER, paper preset as now (no early stop, best evaluation handed over, no entropy term, ratio 1)', '--method cider --preset paper', ['bullet-paper/paper-noent-r1-s%d' % s for s in range(1, 6)])
rows('CIDER, paper preset with the entropy term in the critic\'s target', '--method cider --preset paper --config paper_entropy.json', ['bullet-paper/paper-entropy-s%d' % s for s in range(1, 6)])
rows('Finetune, paper preset as now', '--method finetune --preset paper', ['bullet-paper/paper-noent-finetune-s%d' % s for s in range(1, 6)])
rows('Finetune + Replay, paper preset as now', '--method replay --preset paper', ['bullet-paper/paper-noent-replay-s%d' % s for s in range(1, 6)])
rows('DisCoRL, paper preset as now', '--method discorl --preset paper --data paper-experts-sS', ['bullet-paper/paper-discorl-s%d' % s for s in range(1, 6)])
rows('Finetune, paper preset before the ninth session', '--method finetune --preset paper --config paper_before.json', ['bullet-paper/paper-finetune-s%d' % s for s in range(1, 6)])
rows('Finetune + Replay, paper preset before the ninth session', '--method replay --preset paper --config paper_before.json', ['bullet-paper/paper-replay-s%d' % s for s in range(1, 6)])
rows('CIDER, quick preset (the previous section\'s n = 0.25 row)', '--method cider --preset quick --config quick_before.json', ['bullet-part2/ratio4-s%d' % s for s in range(1, 6)], False)
rows('CIDER, quick preset, no early stop', '--method cider --preset quick --config nostop.json', ['bullet-paper/quick-nostop-s%d' % s for s in range(1, 6)])
rows('CIDER, quick preset, no entropy term in the backup', '--method cider --preset quick --config noent.json', ['bullet-paper/quick-noent-s%d' % s for s in range(1, 6)])
rows('CIDER, quick preset, target entropy -5', '--method cider --preset quick --config tent5.json', ['bullet-paper/quick-tent5-s%d' % s for s in range(1, 6)])
rows('CIDER, quick preset, evaluation every 1000 steps', '--method cider --preset quick --config eval1000.json', ['bullet-paper/quick-eval1000-s%d' % s for s in range(1, 6)])
rows('Finetune, quick preset', '--method finetune --preset quick --config quick_before.json', ['bullet-bc/finetune-s1', 'bullet-part2/finetune-s2', 'bullet-part2/finetune-s3', 'bullet-part2/finetune-s4', 'bullet-part2/finetune-s5'], False)
rows('Finetune + Replay, quick preset', '--method replay --preset quick --config quick_before.json', ['bullet-bc/replay-s1', 'bullet-part2/replay-s2', 'bullet-part2/replay-s3', 'bullet-part2/replay-s4', 'bullet-part2/replay-s5'], False)
rows('DisCoRL (125k steps), quick preset', '--method discorl --preset quick --data experts-sS', ['bullet-part2/discorl125k-s1', 'bullet-part2/discorl125k-s2', 'bullet-part2/discorl125k-s3', 'bullet-part2/discorl-s4', 'bullet-part2/discorl-s5'], False)
# The quick preset as it is now (128-wide, 10k-step stages, whole stages with the best evaluation
# handed over, no entropy term); run as --preset paper --config w128.json --steps 10000 --ratio R,
# which --print-config shows to be the same configuration as --preset quick [--ratio R].
rows('CIDER, quick preset as now (3 distillation updates per RL update)', '--method cider --preset quick', ['bullet-quick/w128-10k-r3-s%d' % s for s in range(1, 6)])
rows('CIDER, quick preset with 5 distillation updates per RL update', '--method cider --preset quick --ratio 5', ['bullet-quick/w128-10k-r5-s%d' % s for s in range(1, 6)])
rows('CIDER, quick preset with 8 distillation updates per RL update', '--method cider --preset quick --ratio 8', ['bullet-quick/w128-10k-r8-s%d' % s for s in range(1, 6)])
