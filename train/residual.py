"""Residual policies start as the analytic controller.

The action of a residual env is a correction added to the controller's force
(``tau = tau_controller + scale * a * tau_max``), so a policy whose deterministic
action is zero reproduces the controller exactly. :func:`zero_init_policy_output`
sets the last layer of the policy mean to zero (weights and bias), so the first
deterministic evaluation of a fresh residual policy equals the baseline.
"""

from __future__ import annotations

import torch


def _zero_linear(layer: torch.nn.Module) -> None:
    with torch.no_grad():
        layer.weight.zero_()
        if layer.bias is not None:
            layer.bias.zero_()


def zero_init_policy_output(model) -> None:
    """Zero the layer that outputs the action mean of a PPO, SAC or TD3 policy."""
    policy = model.policy
    if hasattr(policy, "action_net"):  # PPO / A2C: Gaussian mean layer
        _zero_linear(policy.action_net)
        return
    actor = getattr(policy, "actor", None)
    if actor is None:
        raise ValueError(f"zero_init_policy_output: unsupported policy {type(policy).__name__}")
    if hasattr(actor, "mu") and isinstance(actor.mu, torch.nn.Linear):  # SAC: tanh(mu)
        _zero_linear(actor.mu)
        return
    # TD3: actor.mu is Sequential(..., Linear, Tanh); zero the last Linear (and the target's).
    for net in (actor, getattr(policy, "actor_target", None)):
        if net is None:
            continue
        linears = [m for m in net.mu if isinstance(m, torch.nn.Linear)]
        _zero_linear(linears[-1])
