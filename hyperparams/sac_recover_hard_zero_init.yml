# SAC on Recover-v0's hard pushes (150-600 N, as hyperparams/ppo_recover_hard*.yml), for the residual
# on the scripted stepper: the actor's output layer zeroed (zero_initial_action, so it starts at the
# stepper), a 10x lower learning rate than sac.yml, a fixed small entropy weight (a residual is meant
# to stay near zero; not tuned) and learning from the first batch on: SB3 takes uniformly random actions until learning_starts, and random
# residuals over 2000 steps filled the buffer with falls (episodes of 132 steps in a first try).
dbfc_gym/Recover-v0:
  n_timesteps: 50000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  zero_initial_action: true
  learning_rate: 3.0e-5
  buffer_size: 300000
  batch_size: 256
  learning_starts: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 0.001
  policy_kwargs: "dict(net_arch=[256, 256], log_std_init=-3.0)"
  env_kwargs:
    push_force: [150.0, 600.0]
