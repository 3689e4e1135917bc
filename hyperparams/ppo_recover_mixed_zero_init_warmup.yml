# hyperparams/ppo_recover_hard_zero_init_warmup.yml (the zero-initialised residual on the scripted
# stepper, the value function alone for the first 20k steps) on pushes of 50-450 N for 0.1 s:
# Balance-v0's 50-150 N and the range above it where a step is needed (the humanoid's ankle bound
# is 29-43 N·s), without the 450-600 N the stepper itself falls to (it survives 98 % of 100
# episodes here, 86 % on 150-600 N). 200k steps.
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
