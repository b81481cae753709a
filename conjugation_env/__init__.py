"""conjugation_env: an agent-based simulator of bacterial conjugation (DiSCUS model).

The simulator core is :mod:`conjugation_env.sim` (no RL library imported).
"""

__version__ = "0.1.0"
