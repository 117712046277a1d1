"""The macro level's environment side: the MacroEnv contract, the collector, rewards, envs."""

from lucid_cli.macro.collect import Collector, MacroEnv, MacroStep, random_policy
from lucid_cli.macro.reward import MacroLayout, MacroReward

__all__ = ["Collector", "MacroEnv", "MacroLayout", "MacroReward", "MacroStep", "random_policy"]
