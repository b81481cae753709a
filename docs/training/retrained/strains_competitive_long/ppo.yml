# strains_v0, parameter sharing, reward_mode competitive: the shipped training/hyperparams/ppo.yml
# entry with six times its budget (180 000 agent steps = 30 000 env steps = 1200 episodes of 25
# decisions); three times strains_competitive/ppo.yml
conjugation_env/strains_v0:
  n_envs: 1
  n_timesteps: 180000
  policy: MlpPolicy
  n_steps: 150
  batch_size: 150
  n_epochs: 10
  gamma: 1.0
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  ent_coef: 0.0
  env_kwargs: {reward_mode: competitive, grid_shape: 12}
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}}
