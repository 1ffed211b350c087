# PPO hyperparameters keyed by env id, in rl-baselines3-zoo's format.
TwoLinkArmObstacles-v0:
  n_envs: 16
  n_timesteps: !!float 6e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-0.5, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
