# PPO hyperparameters by env id (RL Baselines3 Zoo layout).  Keys other than
# n_envs, n_timesteps, policy, normalize and env_kwargs go to PPO(...).
# Untuned starting points: the long runs are not done yet (issue 5).
conjugation_env/Mixing-v0:
  n_envs: 2
  n_timesteps: 200000
  policy: MultiInputPolicy
  n_steps: 256          # per env; an episode is 22 decisions
  batch_size: 64
  n_epochs: 10
  gamma: 1.0            # the return is Y(end) - Y(start): no discounting
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.01
  normalize: false
conjugation_env/Flow-v0:
  n_envs: 2
  n_timesteps: 200000
  policy: MultiInputPolicy
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 1.0
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  normalize: false
conjugation_env/Conjugation-v0:
  n_envs: 2
  n_timesteps: 200000
  policy: MultiInputPolicy
  n_steps: 256
  batch_size: 64
  gamma: 1.0
  env_kwargs: {scene: traps, action_mode: flow+mix}
