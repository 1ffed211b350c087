# SAC + HER hyperparameters keyed by env id, in rl-baselines3-zoo's format: read by
# `python -m arm_nav_train.her` and by rl-zoo3's `train` (through `arm-nav zoo train --algo sac -conf ...`).
# What each choice bought is measured in docs/integrations.md (HER on the goal env).
TwoLinkArmObstaclesGoal-v0:
  n_timesteps: !!float 5e4
  policy: 'MultiInputPolicy'
  # Training episodes end after 100 steps (10 s; the median optimal time is about 11 s): many short
  # episodes from random starts. HER samples only from ended episodes, so learning starts after the
  # first. Evaluation keeps the env's own 1,000-step limit.
  env_kwargs:
    min_random_obstacles: 0
    max_random_obstacles: 0
    max_episode_steps: 100
  # No VecNormalize: the extractor scales by the reach and computes the vector between the goals in metres.
  # 1 / (1 - gamma) = 100 steps, the goal env's failure_penalty: ending an episode early never pays.
  gamma: 0.99
  learning_starts: 1000
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4)"
  policy_kwargs: "dict(net_arch=[64, 64], features_extractor_class=GoalRelativeExtractor)"
