"""Hand-set weights of the planner-structured networks for the tests."""

from __future__ import annotations

import torch


def eq7_cost(net, c: float) -> None:
    """Set ``net``'s cost network (``cost_net`` of :class:`baselines.networks.planner_vin.
    PlannerVIN` and the networks built on it) to Eq. 7's ``-log(1 - P) + c`` exactly: hidden
    unit 0 copies the Eq. 6 feature, the output adds ``c`` over the network's floor."""
    with torch.no_grad():
        for p in net.cost_net.parameters():
            p.zero_()
        net.cost_net[0].weight[0, 1, 0, 0] = 1.0
        net.cost_net[2].weight[0, 0, 0, 0] = 1.0
        net.cost_net[2].bias[0] = c - net.min_cost
