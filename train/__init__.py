"""PPO training on ``TwoLinkArmObstacles-v0`` and loading of trained policies (the ``train`` extra)."""
