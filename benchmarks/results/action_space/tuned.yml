ppo:
  dbfc_gym/Balance-v0:
    dbfc:
      batch_size: 128
      clip_range: 0.2
      ent_coef: 0.00010103277456997324
      gae_lambda: 0.95
      gamma: 0.99
      learning_rate: 0.0008985084719406059
      n_envs: 2
      n_epochs: 10
      n_steps: 512
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.7364042751912157)
    dbfc_residual:
      batch_size: 256
      clip_range: 0.3
      ent_coef: 2.2980148444982666e-08
      gae_lambda: 0.95
      gamma: 0.99
      learning_rate: 1.7240460099242286e-05
      n_envs: 2
      n_epochs: 10
      n_steps: 1024
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.6664665691086646)
    pd:
      batch_size: 128
      clip_range: 0.3
      ent_coef: 3.8247905243798514e-08
      gae_lambda: 0.95
      gamma: 0.98
      learning_rate: 4.274218324036843e-05
      n_envs: 2
      n_epochs: 5
      n_steps: 2048
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.3241101850023922)
    torque:
      batch_size: 256
      clip_range: 0.3
      ent_coef: 2.393505584344658e-06
      gae_lambda: 0.9
      gamma: 0.98
      learning_rate: 0.00014894497971271945
      n_envs: 2
      n_epochs: 10
      n_steps: 512
      n_timesteps: 30000
      normalize: true
      policy: MlpPolicy
      policy_kwargs: dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.23779360577767683)
