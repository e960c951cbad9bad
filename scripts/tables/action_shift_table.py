"""Per earlier task of a finished continual run: how far the final policy's deterministic action
(tanh of the mean) is from its last teacher's (the policy before the last stage, whose outputs the
run's teacher cache holds) on the task's archived states: the mean and 95th percentile of the L2
distance over all states and over the last 10 steps before each success; beside them the task's
S before and after the last stage and the stage's KL drift. Needs a run directory (learner/,
archives/, teacher_cache/, report.json: the driver's --out) and the Python module:

    PYTHONPATH=build/python /usr/bin/python3 scripts/tables/action_shift_table.py RUN_DIR
"""
import json, sys
import numpy as np
import cider

run = sys.argv[1]
rep = json.load(open(run + "/report.json"))
archives = cider.load_archives(run)
cache = cider.load_teacher_cache(run + "/teacher_cache")
env = cider.bullet.make(archives[0].task)
learner = cider.Learner(env, config=rep["config"]["rlpd"], seed=1)
learner.load(run + "/learner")
m = rep["success_matrix"]["mean"]
n = len(m)
kl = rep["stages"][-1]["teacher_kl"]
print(f"{'task':22s} {'S before':>8s} {'S after':>7s} {'KL':>6s} {'mean|da|':>9s} {'p95|da|':>8s} {'near-seat mean|da|':>19s} {'p95':>6s}")
for i, entry in enumerate(cache["tasks"]):
    t = archives[i].transitions
    states = t.states
    teacher = np.tanh(entry["mean"])
    mine = np.stack([learner.act(s) for s in states])
    d = np.linalg.norm(mine - teacher, axis=1)
    success = (t.terminated.astype(bool)) & (t.rewards > 0.5)
    near = np.zeros(len(states), bool)
    for j in np.nonzero(success)[0]:
        near[max(0, j - 9): j + 1] = True
    dn = d[near]
    print(f"{archives[i].task:22s} {100*m[i][n-2]:8.0f} {100*m[i][n-1]:7.0f} {kl[i]:6.2f} {d.mean():9.3f} {np.percentile(d,95):8.3f} {dn.mean() if len(dn) else float('nan'):19.3f} {np.percentile(dn,95) if len(dn) else float('nan'):6.3f}")
