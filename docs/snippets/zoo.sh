# rl-zoo3: train with the project's hyperparameters (-conf: without it zoo silently uses its own),
# evaluate without rendering, and record a video of the shipped model
python -m rl_zoo3.train --algo ppo --env TwoLinkArmObstacles-v0 --gym-packages arm_nav_env -conf train/hyperparams/ppo.yml -n 8192 -f runs/zoo --seed 0
python -m rl_zoo3.enjoy --algo ppo --env TwoLinkArmObstacles-v0 --gym-packages arm_nav_env -f train/models --exp-id 2 -n 2000 --no-render
arm-nav zoo record_video --algo ppo --env TwoLinkArmObstacles-v0 -f train/models --exp-id 2 -n 300 -o runs/zoo-video
