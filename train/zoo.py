"""rl-zoo3's scripts with the env registered: ``arm-nav zoo SCRIPT [zoo's arguments]``.

rl-zoo3's ``record_video`` has no ``--gym-packages`` option and looks the
env id up in its own table (a prefixed ``arm_nav_env:...`` id raises
``KeyError``), so it cannot import the package. This runs any of its scripts
(``record_video``, ``enjoy``, ``train``) after importing ``arm_nav_env``, with the features extractors
that our hyperparameter files name in scope of zoo's ``policy_kwargs`` evaluation::

    arm-nav zoo record_video --algo ppo --env TwoLinkArmObstacles-v0 -f train/models --exp-id 2 -n 500
"""

from __future__ import annotations

import runpy
import sys

SCRIPTS = ("record_video", "enjoy", "train")
HYPERPARAMETER_NAMES = ("ObstacleSetExtractor", "GoalRelativeExtractor")
"""The features extractors (``arm_nav_train.features``) that our hyperparameter files' ``policy_kwargs`` may name."""


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.zoo") -> None:
    """Run ``rl_zoo3.<script>`` with ``argv[1:]`` as its arguments (``arm-nav zoo`` passes its own ``prog``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    usage = f"usage: {prog} {{{','.join(SCRIPTS)}}} [rl-zoo3's arguments]"
    if argv in (["-h"], ["--help"]):
        print(usage)
        return
    if not argv or argv[0] not in SCRIPTS:
        raise SystemExit(usage)
    import rl_zoo3.exp_manager

    import arm_nav_env  # noqa: F401  (registers TwoLinkArmObstacles-v0)
    from arm_nav_train import features

    # zoo evaluates a file's policy_kwargs in its own module: our files name our extractors there.
    for name in HYPERPARAMETER_NAMES:
        setattr(rl_zoo3.exp_manager, name, getattr(features, name))
    sys.argv = [f"rl_zoo3.{argv[0]}", *argv[1:]]
    runpy.run_module(f"rl_zoo3.{argv[0]}", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
