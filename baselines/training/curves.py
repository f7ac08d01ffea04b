"""The learning curve of a training run: the agent's P(>= k) and the reference's against steps."""

from __future__ import annotations

import os
from typing import Any

__all__ = ["learning_curve"]


def learning_curve(log: list[dict[str, Any]], path: str | os.PathLike, title: str = "") -> None:
    """Agent P(>= k) with its 95 % interval and the reference's against training steps (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavthreat_env.atomic import atomic_write

    steps = [r["timesteps"] for r in log]
    fig, ax = plt.subplots(figsize=(6, 4))
    k = log[0]["k"] if log else 1
    ax.plot(steps, [r["agent_p_at_least_k"] for r in log], "o-", label="agent")
    ax.fill_between(
        steps,
        [r["agent_ci_low"] for r in log],
        [r["agent_ci_high"] for r in log],
        alpha=0.25,
        label="agent 95% interval",
    )
    if log:
        ax.axhline(log[-1]["reference_p_at_least_k"], color="k", ls="--", label="reference")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"P(at least {k} arrive)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
