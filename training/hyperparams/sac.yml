# SAC (Box actions: Flow-v0, Conjugation-v0 in "flow" / "flow+mix" mode).
conjugation_env/Flow-v0:
  n_envs: 1
  n_timesteps: 100000
  policy: MultiInputPolicy
  learning_rate: 3.0e-4
  buffer_size: 50000
  learning_starts: 500
  batch_size: 128
  gamma: 0.99
conjugation_env/Conjugation-v0:
  n_envs: 1
  n_timesteps: 100000
  policy: MultiInputPolicy
  gamma: 0.99
  env_kwargs: {scene: traps, action_mode: flow+mix}
