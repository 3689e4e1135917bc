# The action-space benchmark's hyperparameter search (benchmarks/action_space.py tune): the same
# space, number of trials and steps per trial for every action mode, rl-baselines3-zoo's ranges
# narrowed to this machine's budget. Each entry: loguniform [low, high], uniform [low, high] or
# choice [values]. ``net_width`` (hidden units of both layers) and ``log_std_init`` go into
# policy_kwargs; everything else is an SB3 argument.
ppo:
  learning_rate: {loguniform: [1.0e-5, 1.0e-3]}
  n_steps: {choice: [256, 512, 1024, 2048]}
  batch_size: {choice: [64, 128, 256]}
  n_epochs: {choice: [5, 10]}
  gamma: {choice: [0.98, 0.99, 0.995]}
  gae_lambda: {choice: [0.9, 0.95, 0.98]}
  clip_range: {choice: [0.1, 0.2, 0.3]}
  ent_coef: {loguniform: [1.0e-8, 1.0e-2]}
  log_std_init: {uniform: [-2.0, 0.0]}
  net_width: {choice: [64, 128, 256]}
sac:
  learning_rate: {loguniform: [1.0e-4, 2.0e-3]}
  batch_size: {choice: [128, 256, 512]}
  gamma: {choice: [0.98, 0.99, 0.995]}
  tau: {choice: [0.005, 0.01, 0.02]}
  train_freq: {choice: [1, 4, 8]}
  learning_starts: {choice: [1000, 5000]}
  log_std_init: {uniform: [-3.0, -0.5]}
  net_width: {choice: [128, 256]}
