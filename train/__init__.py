"""Training (PPO, imitation, SAC + HER on the goal env) and loading of trained policies (the ``train`` extra)."""
