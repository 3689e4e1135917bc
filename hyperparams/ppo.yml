# PPO hyperparameters per environment (rl-baselines3-zoo style). Keys besides the SB3 PPO
# arguments: n_timesteps (default budget), n_envs, normalize (VecNormalize), env_kwargs.
# The default budget of Balance-v0 finishes in a few minutes on 2 cores: `python train.py`.
dbfc_gym/Balance-v0:
  n_timesteps: 30000
  n_envs: 2
  normalize: true
  policy: MlpPolicy
  n_steps: 512
  batch_size: 128
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)"

dbfc_gym/Posture-v0:
  n_timesteps: 100000
  n_envs: 2
  normalize: true
  policy: MlpPolicy
  n_steps: 512
  batch_size: 128
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)"

dbfc_gym/Lift-v0:
  n_timesteps: 100000
  n_envs: 2
  normalize: true
  policy: MlpPolicy
  n_steps: 512
  batch_size: 128
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)"

dbfc_gym/Walk-v0:
  n_timesteps: 200000
  n_envs: 2
  normalize: true
  policy: MlpPolicy
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5)"

# The stepping task: Balance-v0's setting (the benchmark tunes it there), a budget for its larger
# pushes and its step fields.
dbfc_gym/Recover-v0:
  n_timesteps: 200000
  n_envs: 2
  normalize: true
  policy: MlpPolicy
  n_steps: 512
  batch_size: 128
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)"
