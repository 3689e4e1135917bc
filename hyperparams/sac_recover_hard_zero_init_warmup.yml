# hyperparams/sac_recover_hard_zero_init.yml with the Q networks trained alone for the first 10k
# steps (critic_warmup_steps): without it the actor followed an untrained critic from the first
# batch and left the stepper at once (0 % survival at 10k steps, 1 % at 50k).
dbfc_gym/Recover-v0:
  n_timesteps: 50000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  zero_initial_action: true
  critic_warmup_steps: 10000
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
