"""Stable-Baselines3 training for the conjugation_env envs: ``python -m training.train``."""
