# Recover-v0 with pushes up to ~2x the ankle bound (issue 11's learned policy): the setting the
# action-space benchmark tuned on Balance-v0 for dbfc_residual (hyperparams/tuned.yml), 200k steps.
# 150-600 N for 0.1 s = 15-60 N·s on the humanoid, whose ankle bound is 29-43 N·s by direction
# (the default 50-150 N stays below half of it: no push there needs a step).
dbfc_gym/Recover-v0:
  n_timesteps: 200000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0008985084719406059
  clip_range: 0.2
  ent_coef: 0.00010103277456997324
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.7364042751912157)"
  env_kwargs:
    push_force: [150.0, 600.0]
