# hyperparams/ppo_recover_mixed_zero_init_warmup.yml (the zero-initialised residual, the value
# function alone for the first 20k steps, 50-450 N pushes, 200k steps) on a stepper with quicker
# weight transfers: 0.02 s before lift-off and after touchdown instead of 0.03 / 0.05 s
# (`stepping` below). The scripted stepper with them survives 47 of the 64 grid pushes of
# benchmarks/push_grid.py where the defaults survive 40 (the G1 37 either way), at the price of
# larger torque changes during the transfers (README, push recovery).
dbfc_gym/Recover-v0:
  n_timesteps: 200000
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
    push_force: [50.0, 450.0]
    stepping: {shift_duration: 0.02, settle_duration: 0.02}
