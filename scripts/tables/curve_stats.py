"""Shared by the table scripts: a kept whole run's report, and how a stage's periodic evaluations
behave once the policy is good."""
import json, os, statistics as st


def report(base, run):
    """The report of docs/data/bullet-paper/<run> if it is kept, else None."""
    f = os.path.join(base, 'bullet-paper', run, 'report.json')
    return json.load(open(f)) if os.path.isfile(f) else None


def whole_run(base, run):
    """The same if the run has all six stages, else None."""
    r = report(base, run)
    return r if r and len(r['stages']) >= 6 else None


def first_good(stage, in_a_row=1):
    """Of a report's stage: its evaluations without the one at step 0, and the index of the first
    that ends in_a_row evaluations in a row at >= 90% (or None; 2 is the stage criterion)."""
    c = stage['learning_curve']['success'][1:]
    return c, next((i for i in range(in_a_row - 1, len(c)) if min(c[i - in_a_row + 1:i + 1]) >= 0.9), None)


def thinned(stage, every, offset=0):
    """The same stage with only its first evaluation at or after each offset + k * every env steps
    (as if evaluated every `every` steps from `offset` on; the evaluation at step 0 stays)."""
    c = stage['learning_curve']
    x = c['env_steps']
    keep = [i for i in range(len(x)) if i == 0 or (x[i] - offset) // every > (x[i - 1] - offset) // every]
    curve = {k: [v[i] for i in keep] if isinstance(v, list) and len(v) == len(c['env_steps']) else v for k, v in c.items()}
    return dict(stage, learning_curve=curve)


def after_first_good(stage):
    """The evaluations after the stage's first >= 90% (none if it never got there)."""
    c, first = first_good(stage)
    return c[first + 1:] if first is not None else []


def holds(stage):
    """Of a report's stage: its evaluations without the one at step 0 (mean, %), the env steps of the
    first >= 90%, the lowest later one (%) and how many later ones fell below 80%, of how many."""
    (c, first), x = first_good(stage), stage['learning_curve']['env_steps'][1:]
    after = after_first_good(stage)
    return dict(mean=100 * st.mean(c) if c else float('nan'), first=x[first] if first is not None else None,
                low=100 * min(after) if after else None, nbelow=sum(v < 0.8 for v in after), nafter=len(after))
