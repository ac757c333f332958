"""rpgkit: Robust Policy Gating for multi-skill humanoid control on the Unitree G1."""

__version__ = "0.1.0"
