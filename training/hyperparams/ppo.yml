# PPO hyperparameters by env id (RL Baselines3 Zoo layout).  Keys other than
# n_envs, n_timesteps, policy, normalize and env_kwargs go to PPO(...).
conjugation_env/Mixing-v0:
  n_envs: 2
  n_timesteps: 16000    # ~730 episodes of 22 decisions
  policy: MultiInputPolicy
  n_steps: 264          # per env: 12 whole episodes
  batch_size: 132
  n_epochs: 10
  gamma: 1.0            # the return is Y(end) - Y(start): no discounting
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  ent_coef: 0.0         # an entropy bonus pushes p(mix) to 1/2, i.e. mixing at once
  normalize: false
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}}
  # start at p(mix) = 0.05 per decision, so first mixes spread over the episode; from
  # the uniform start PPO mixed at the first decision and never found later mixes
  initial_action_probs: [0.95, 0.05]
conjugation_env/Flow-v0:
  n_envs: 2
  n_timesteps: 20000    # 800 episodes of 25 decisions
  policy: MultiInputPolicy
  n_steps: 250          # per env: 10 whole episodes
  batch_size: 125
  n_epochs: 10
  gamma: 1.0
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  ent_coef: 0.0
  normalize: false
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}}
conjugation_env/Conjugation-v0:
  n_envs: 2
  n_timesteps: 200000
  policy: MultiInputPolicy
  n_steps: 256
  batch_size: 64
  gamma: 1.0
  env_kwargs: {scene: traps, action_mode: flow+mix}
# strains_v0 with parameter sharing (training/train_strains.py): timesteps are
# agent steps (env steps x 6 strains in traps)
conjugation_env/strains_v0:
  n_envs: 1
  n_timesteps: 30000
  policy: MlpPolicy
  n_steps: 150          # per agent slot: 6 episodes of 25 decisions
  batch_size: 150
  n_epochs: 10
  gamma: 1.0
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  ent_coef: 0.0
  env_kwargs: {reward_mode: cooperative, grid_shape: 12}
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}}
