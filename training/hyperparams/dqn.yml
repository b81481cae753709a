# DQN (Discrete actions: Mixing-v0, Conjugation-v0 in "mix" mode).
conjugation_env/Mixing-v0:
  n_envs: 1
  n_timesteps: 16000       # the PPO budget: ~730 episodes of 22 decisions (~15-20 min here)
  policy: MultiInputPolicy
  learning_rate: 3.0e-4
  buffer_size: 16000       # every transition of the run
  learning_starts: 1000
  batch_size: 64
  gamma: 1.0               # the return is Y(end) - Y(start): no discounting
  target_update_interval: 250
  train_freq: 4
  gradient_steps: 1
  # epsilon-greedy mixes at a random decision with chance eps/2 per decision: a long
  # decay lets the late mixing times (the tuned 320 min is decision 10 of 22) be tried
  exploration_fraction: 0.5
  exploration_final_eps: 0.02
  policy_kwargs: {net_arch: [64, 64]}