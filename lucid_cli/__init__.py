"""LUCID on MuJoCo: hierarchical model-based RL for humanoid loco-manipulation."""

__version__ = "0.1.0"
