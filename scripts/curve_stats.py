"""Shared by the table scripts: how a stage's periodic evaluations behave once the policy is good."""
import statistics as st


def holds(stage):
    """Of a report's stage: its evaluations without the one at step 0 (mean, %), the env steps of the
    first >= 90%, the lowest later one (%) and how many later ones fell below 80%, of how many."""
    c, x = stage['learning_curve']['success'][1:], stage['learning_curve']['env_steps'][1:]
    first = next((i for i, v in enumerate(c) if v >= 0.9), None)
    after = c[first + 1:] if first is not None else []
    return dict(mean=100 * st.mean(c) if c else float('nan'), first=x[first] if first is not None else None,
                low=100 * min(after) if after else None, nbelow=sum(v < 0.8 for v in after), nafter=len(after))
