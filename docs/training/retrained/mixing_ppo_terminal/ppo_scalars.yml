conjugation_env/Mixing-v0:
  n_envs: 2
  n_timesteps: 16000
  policy: MultiInputPolicy
  n_steps: 264
  batch_size: 132
  n_epochs: 10
  gamma: 1.0
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  ent_coef: 0.0
  normalize: false
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}}
  initial_action_probs: [0.95, 0.05]
  env_kwargs: {grid_obs: false}
