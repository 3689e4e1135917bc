# hyperparams/ppo_recover_hard_zero_init_warmup.yml for 500k steps: does the warmed-up, zero-initialised
# residual improve on the scripted stepper with 5x the data?
dbfc_gym/Recover-v0:
  n_timesteps: 500000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  zero_initial_action: true
  critic_warmup_steps: 20000
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-5
  clip_range: 0.2
  ent_coef: 0.00010103277456997324
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-3.0)"
  env_kwargs:
    push_force: [150.0, 600.0]
