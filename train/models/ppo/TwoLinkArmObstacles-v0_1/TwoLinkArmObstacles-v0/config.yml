# rl-zoo3's config.yml for the shipped model: its hyperparameters, and the VecNormalize settings
# that make zoo's enjoy load TwoLinkArmObstacles-v0/vecnormalize.pkl (written from config.json).
batch_size: 1024
ent_coef: 0.0
gae_lambda: 0.95
gamma: 0.99
max_grad_norm: 0.5
n_epochs: 10
n_steps: 256
normalize:
  norm_obs: true
  norm_reward: true
policy: MlpPolicy
vf_coef: 0.5
