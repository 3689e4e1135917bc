# Walk-v0 dbfc_residual with the benchmark's Balance-v0 tuned setting for the mode
# (hyperparams/tuned.yml) but a 30x lower learning rate and a smaller initial std (0.05 of an action
# unit instead of 0.18), 120k steps: the benchmark's tuned runs leave the scripted walker by 80k-200k
# steps (README, "Action-space benchmark"); does PPO keep it when it moves more slowly?
dbfc_gym/Walk-v0:
  n_timesteps: 120000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-5
  clip_range: 0.2
  ent_coef: 0.00010103277456997324
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-3.0)"
