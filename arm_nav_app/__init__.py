"""The ``arm-nav`` app: commands, comparisons, reports and videos over the env, the baselines and training."""
