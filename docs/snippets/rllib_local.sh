# Ray RLlib PPO on a local Ray instance (the rllib venv), one iteration, then the checkpoint in compare
arm-nav rllib --out runs/rllib-snippet --iterations 1 --force
arm-nav compare --policy lyapunov --policy runs/rllib-snippet/checkpoint --family random --episodes 20 --videos 0 --out runs/rllib-compare --force
