# DQN (Discrete actions: Mixing-v0, Conjugation-v0 in "mix" mode).
conjugation_env/Mixing-v0:
  n_envs: 1
  n_timesteps: 100000
  policy: MultiInputPolicy
  learning_rate: 1.0e-4
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 1.0
  target_update_interval: 500
  train_freq: 4
  exploration_fraction: 0.3
  exploration_final_eps: 0.05
