# rl-zoo3's config.yml for the shipped model: its fine-tuning hyperparameters (train/hyperparams/ppo-finetune.yml)
# and the VecNormalize settings (rewards only: the policy scales its own observations).
batch_size: 1024
clip_range: 0.1
ent_coef: 0.0
gae_lambda: 0.95
gamma: 0.99
learning_rate: 5.0e-05
max_grad_norm: 0.5
n_epochs: 5
n_steps: 256
normalize:
  norm_obs: false
  norm_reward: true
policy: MlpPolicy
target_kl: 0.02
vf_coef: 0.5
