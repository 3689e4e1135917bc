# TD3 hyperparameters per environment (rl-baselines3-zoo style); see ppo.yml for the extra keys.
# noise_type/noise_std: Gaussian action noise on the normalised [-1, 1] action.
dbfc_gym/Balance-v0: &default
  n_timesteps: 50000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  learning_rate: 1.0e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"
dbfc_gym/Posture-v0: *default
dbfc_gym/Lift-v0: *default
dbfc_gym/Walk-v0: *default
dbfc_gym/Recover-v0: *default
