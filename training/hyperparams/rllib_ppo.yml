# RLlib PPO hyperparameters by env id (training/rllib_train.py).  Keys other than
# env_kwargs, model, timesteps and env_runners go to PPOConfig.training(...).
# Untuned starting points, as the SB3 ones (ppo.yml): the long runs are not done yet.
# flat_obs: RLlib's default PPO model is an MLP over one flat Box.
conjugation_env/Mixing-v0:
  env_kwargs: {flat_obs: true}
  env_runners: 2
  timesteps: 200000
  model: {fcnet_hiddens: [256, 256]}
  train_batch_size_per_learner: 512   # an episode is 22 decisions
  minibatch_size: 64
  num_epochs: 10
  gamma: 1.0                          # the return is Y(end) - Y(start): no discounting
  lambda_: 0.95
  lr: 3.0e-4
  entropy_coeff: 0.01
conjugation_env/Flow-v0:
  env_kwargs: {flat_obs: true}
  env_runners: 2
  timesteps: 200000
  model: {fcnet_hiddens: [256, 256]}
  train_batch_size_per_learner: 512
  minibatch_size: 64
  num_epochs: 10
  gamma: 1.0
  lambda_: 0.95
  lr: 3.0e-4
  entropy_coeff: 0.0
conjugation_env/Conjugation-v0:
  env_kwargs: {flat_obs: true}
  env_runners: 2
  timesteps: 200000
  model: {fcnet_hiddens: [256, 256]}
  train_batch_size_per_learner: 512
  minibatch_size: 64
  num_epochs: 10
  gamma: 1.0
  lambda_: 0.95
  lr: 3.0e-4
# PettingZoo strains_v0 through ParallelPettingZooEnv, one shared policy for every strain;
# a batch counts agent steps of all strains (six in traps).
strains_v0:
  env_kwargs: {flat_obs: true, reward_mode: cooperative}
  env_runners: 2
  timesteps: 200000
  model: {fcnet_hiddens: [256, 256]}
  train_batch_size_per_learner: 1024
  minibatch_size: 128
  num_epochs: 10
  gamma: 1.0
  lambda_: 0.95
  lr: 3.0e-4
  entropy_coeff: 0.01
