#!/usr/bin/env python3
"""Per stage, from cider_continual's progress lines: the temperature, the policy's entropy, the mean TD
target y and the part of it the entropy backup adds (y-entropy), as the stage's mean over its
progress lines (one every log_interval env steps) and the most negative y and y-entropy.

Usage: entropy_term_table.py LOG [LOG...]   (logs of runs whose progress lines carry y and y-entropy)
"""
import re, statistics as st, sys
LINE = re.compile(r'\[(\w+)\] train step (\d+)/.* alpha ([-\d.e]+) H ([-\d.e]+) y ([-\d.e]+) y-entropy ([-\d.e]+)')
print('| run | stage | progress lines | alpha: mean (max) | H: mean | y: mean (min) | y-entropy: mean (min) |')
print('|---|---|---|---|---|---|---|')
for log in sys.argv[1:]:
    stages = {}
    for line in open(log):
        m = LINE.match(line)
        if m: stages.setdefault(m.group(1), []).append([float(g) for g in m.groups()[2:]])
    for k, (task, rows) in enumerate(stages.items()):
        a, h, y, e = zip(*rows)
        print('| %s | %d %s | %d | %.4f (%.4f) | %.2f | %.3f (%.3f) | %.4f (%.4f) |' % (log.rsplit('/', 1)[-1].replace('.log', ''), k + 1, task,
              len(rows), st.mean(a), max(a), st.mean(h), st.mean(y), min(y), st.mean(e) + 0.0, min(e) + 0.0))
