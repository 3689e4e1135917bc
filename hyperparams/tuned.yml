ppo:
  dbfc_gym/Balance-v0:
    dbfc:
      batch_size: 128
      clip_range: 0.2
      ent_coef: 0.00010103277456997324
      gae_lambda: 0.95
      gamma: 0.99
      learning_rate: 0.0008985084719406059
      n_envs: 1
      n_epochs: 10
      n_steps: 512
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.7364042751912157)
    dbfc_residual:
      batch_size: 128
      clip_range: 0.2
      ent_coef: 0.00010103277456997324
      gae_lambda: 0.95
      gamma: 0.99
      learning_rate: 0.0008985084719406059
      n_envs: 1
      n_epochs: 10
      n_steps: 512
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.7364042751912157)
    pd:
      batch_size: 256
      clip_range: 0.3
      ent_coef: 2.2980148444982666e-08
      gae_lambda: 0.95
      gamma: 0.99
      learning_rate: 1.7240460099242286e-05
      n_envs: 1
      n_epochs: 10
      n_steps: 1024
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.6664665691086646)
    torque:
      batch_size: 256
      clip_range: 0.2
      ent_coef: 0.0016598654663071294
      gae_lambda: 0.9
      gamma: 0.98
      learning_rate: 0.00012520653814999459
      n_envs: 1
      n_epochs: 5
      n_steps: 256
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.04276331553447199)
sac:
  dbfc_gym/Balance-v0:
    dbfc:
      batch_size: 256
      buffer_size: 300000
      gamma: 0.99
      gradient_steps: 1
      learning_rate: 0.0010289760686796067
      learning_starts: 1000
      n_envs: 1
      n_timesteps: 50000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=[256, 256], log_std_init=-1.5789151278283788)
      tau: 0.02
      train_freq: 1
    dbfc_residual:
      batch_size: 256
      buffer_size: 300000
      gamma: 0.98
      gradient_steps: 8
      learning_rate: 0.00018696268012559432
      learning_starts: 5000
      n_envs: 1
      n_timesteps: 50000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.759753980265092)
      tau: 0.01
      train_freq: 8
    pd:
      batch_size: 128
      buffer_size: 300000
      gamma: 0.99
      gradient_steps: 1
      learning_rate: 0.0005176340429875835
      learning_starts: 1000
      n_envs: 1
      n_timesteps: 50000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=[256, 256], log_std_init=-2.782176750746148)
      tau: 0.01
      train_freq: 1
    torque:
      batch_size: 256
      buffer_size: 300000
      gamma: 0.98
      gradient_steps: 8
      learning_rate: 0.00018696268012559432
      learning_starts: 5000
      n_envs: 1
      n_timesteps: 50000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.759753980265092)
      tau: 0.01
      train_freq: 8
