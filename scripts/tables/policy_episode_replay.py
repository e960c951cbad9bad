"""For a finished continual run made with archive.policy_episodes > 0: replays, with the run's
final policy, the handed-over policy's archived episodes of each earlier task (same start states:
the seeds are derived as ContinualLoop derives them) and tells, per task, how often the
episode that succeeded at hand-over still succeeds, how far the final policy's action is from the
handed-over policy's on the archived states (all of them, and the last 10 before a success), and
after how many steps the replayed trajectory leaves the archived one (state distance > 1e-3).
Needs the run directory (report.json, learner/, archives/) and the Python module:

    PYTHONPATH=build/python /usr/bin/python3 scripts/tables/policy_episode_replay.py RUN_DIR
"""
import json, os, sys
import numpy as np
import cider

MASK = (1 << 64) - 1


def splitmix64(x):
    x = (x + 0x9E3779B97F4A7C15) & MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & MASK
    return x ^ (x >> 31)


def derive_seed(seed, stream, index):
    return splitmix64((splitmix64(seed ^ splitmix64(stream)) + index) & MASK)


POLICY_EPISODES, EVALUATION = 110, 3  # seed_streams::stage_policy_episodes, seed_streams::evaluation

run = sys.argv[1]
rep = json.load(open(os.path.join(run, "report.json")))
seed = rep["seeds"][0] if isinstance(rep.get("seeds"), list) else int(rep["seeds"])
archives = cider.load_archives(run)
names = sorted(os.listdir(os.path.join(run, "archives")))
learner = cider.Learner(cider.bullet.make(archives[0].task), config=rep["config"]["rlpd"], seed=1)
learner.load(os.path.join(run, "learner"))
m = rep["success_matrix"]["mean"]
n = len(m)
print(f"{'task':22s} {'S k->end':>9s} {'ok at k':>7s} {'still ok':>8s} {'|da| all':>8s} {'|da| end':>8s} {'leaves at':>9s}")
for i in range(n - 1):
    episodes = rep["config"]["archive"].get("policy_episodes", 0)
    if episodes == 0:
        sys.exit("the run was made without archive.policy_episodes")
    t = archives[i].transitions
    env = cider.bullet.make(archives[i].task, operator=False)
    # The policy's episodes lead the archive, whole: its first `episodes` episode ends.
    ends = np.nonzero(t.terminated.astype(bool) | t.truncated.astype(bool))[0][:episodes]
    start, ok_then, ok_now, d_all, d_end, leaves = 0, 0, 0, [], [], []
    for e, end in enumerate(ends):
        states, actions = t.states[start:end + 1], t.actions[start:end + 1]
        success = bool(t.terminated[end]) and t.rewards[end] > 0.5
        obs = env.reset(derive_seed(derive_seed(seed, POLICY_EPISODES, i), EVALUATION, e))
        assert np.array_equal(obs["state"] if isinstance(obs, dict) else obs, states[0]), "start state differs: seeds not reproduced"
        mine = np.stack([learner.act(s) for s in states])
        d = np.linalg.norm(mine - actions, axis=1)
        d_all.append(d)
        if success:
            ok_then += 1
            d_end.append(d[-10:])
        left, step, done, won = None, 0, False, False
        while not done:
            o = obs["state"] if isinstance(obs, dict) else obs
            if left is None and (step >= len(states) or np.abs(o - states[step]).max() > 1e-3):
                left = step
            obs, _, term, trunc, info = env.step(learner.act(o))
            won = won or bool(info["success"])
            done = term or trunc
            step += 1
        if success and won:
            ok_now += 1
        leaves.append(left if left is not None else step)
        start = end + 1
    da = np.concatenate(d_all)
    de = np.concatenate(d_end) if d_end else np.array([np.nan])
    print(f"{archives[i].task:22s} {100*m[i][i]:4.0f}->{100*m[i][n-1]:3.0f} {ok_then:4d}/{len(ends):2d} {ok_now:8d} {da.mean():8.3f} {de.mean():8.3f} {np.median(leaves):9.0f}")
