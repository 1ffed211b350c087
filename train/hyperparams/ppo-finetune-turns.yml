# ppo-finetune.yml with the extractor's link1_turns inputs (the research log's experiment on the way round link 1).
# Smaller steps than training from scratch: the policy already follows the planner.
TwoLinkArmObstacles-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': False, 'norm_reward': True}"  # the extractor scales by the reach
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 5e-5
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.02
  policy_kwargs: "dict(features_extractor_class=ObstacleSetExtractor, features_extractor_kwargs=dict(link1_turns=True), share_features_extractor=False, log_std_init=-1.6, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
