"""The high-level controller: DreamerV3-style actor-critic in imagination, and the model-free baseline."""

from lucid_cli.hlc.actor_critic import Actor, Critic
from lucid_cli.hlc.distribution import ActionDist, HLAction
from lucid_cli.hlc.dreamer import ACConfig, ActorCritic, imagine

__all__ = ["ACConfig", "ActionDist", "Actor", "ActorCritic", "Critic", "HLAction", "imagine"]
