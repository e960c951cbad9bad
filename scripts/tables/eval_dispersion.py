#!/usr/bin/env python3
"""Are a stage's swings the policy changing, or 20-episode evaluations of a policy that does not?

Usage: eval_dispersion.py [docs/data] [run-prefix ...]
For every kept paper-preset run (docs/data/bullet-paper/<prefix>-sS, default prefixes below: whole
runs, then chip-tray stages resumed from a whole run's state, then the chip tray alone) and every
stage, takes the periodic evaluations after the stage's first >= 90% (as stage_holds_table.py
does) and compares them with what a policy of fixed success rate p (their mean) would give with 20
episodes each: the dispersion ratio (observed variance over p(1-p)/20; about 1 for a fixed policy,
its p-value from 2,000 simulated runs of as many binomial evaluations), and how many evaluations
fell below 80% against how many a fixed policy would give (n P(Binomial(20, p) < 16)).
"""
import math, os, random, statistics as st, sys
from curve_stats import after_first_good, report

EPISODES = 20
PREFIXES = ['paper-nostop', 'paper-noent', 'paper-noent-r1', 'paper-avg', 'paper-avg6', 'stage6-noent', 'stage6-ratio0', 'stage6-r0', 'stage6-r1', 'stage6-r2', 'stage6-frozen',
            'tray-paper-base', 'tray-paper-avg']


def p_below(p, k=16):
    return sum(math.comb(EPISODES, j) * p ** j * (1 - p) ** (EPISODES - j) for j in range(k))


def fixed_policy_variance(p):
    return p * (1 - p) / EPISODES


def dispersion(evals):
    p = st.mean(evals)
    if p in (0.0, 1.0): return p, (0.0 if len(set(evals)) == 1 else float('inf'))
    return p, st.pvariance(evals) / fixed_policy_variance(p)


def p_value(evals, rng, trials=2000):
    p, d = dispersion(evals)
    if d == 0.0: return 1.0
    hits = 0
    for _ in range(trials):
        sim = [sum(rng.random() < p for _ in range(EPISODES)) / EPISODES for _ in evals]
        hits += st.pvariance(sim) / fixed_policy_variance(p) >= d
    return hits / trials


def main():
    base = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'data')
    prefixes = sys.argv[2:] or PREFIXES
    rng = random.Random(1)
    groups = {}  # (kind, prefix) -> [(dispersion, p-value, observed, expected)]
    print('| run | stage | evaluations after the first >= 90% | their mean (%) | dispersion ratio | p (fixed policy) | below 80%: observed | expected of a fixed policy |')
    print('|---|---|---|---|---|---|---|---|')
    for prefix in prefixes:
        for seed in range(1, 6):
            run = '%s-s%d' % (prefix, seed)
            r = report(base, run)
            if not r: continue
            for k in range(len(r['stages'])) if prefix.startswith(('paper', 'tray')) else [5]:
                evals = after_first_good(r['stages'][k])
                if len(evals) < 3: continue
                p, d = dispersion(evals)
                row = (d, p_value(evals, rng), sum(v < 0.8 for v in evals), len(evals) * p_below(p))
                print('| %s | %d %s | %d | %.1f | %.2f | %.3f | %d | %.1f |' % (run, k + 1, r['stages'][k]['task'], len(evals), 100 * p, *row))
                kind = 'chip tray' if r['stages'][k]['task'] == 'chip_tray_placement' else 'earlier five'
                groups.setdefault((kind, prefix), []).append(row)
    print()
    print('| stages | runs | dispersion ratio: median (range) | p < 0.01 | below 80%: observed | expected of fixed policies |')
    print('|---|---|---|---|---|---|')
    for (kind, prefix), rows in groups.items():
        ds = [r[0] for r in rows]
        print('| %s | %s (%d) | %.2f (%.2f-%.2f) | %d of %d | %d | %.1f |' % (kind, prefix, len(rows), st.median(ds), min(ds), max(ds),
              sum(r[1] < 0.01 for r in rows), len(rows), sum(r[2] for r in rows), sum(r[3] for r in rows)))


if __name__ == '__main__':
    main()
