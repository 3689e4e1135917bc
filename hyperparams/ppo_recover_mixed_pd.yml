# The pd baseline of hyperparams/ppo_recover_mixed_zero_init_warmup.yml: the same pushes (50-450 N)
# and budget (200k steps), the setting the
# action-space benchmark tuned on Balance-v0 for pd (hyperparams/tuned.yml).
dbfc_gym/Recover-v0:
  n_timesteps: 200000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 1.7240460099242286e-05
  clip_range: 0.3
  ent_coef: 2.2980148444982666e-08
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.6664665691086646)"
  env_kwargs:
    push_force: [50.0, 450.0]
