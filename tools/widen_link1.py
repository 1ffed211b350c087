"""A copy of a trained PPO model whose features extractor also reads link 1's frame, acting as the model does.

    python tools/widen_link1.py train/models/ppo/TwoLinkArmObstacles-v0_2 runs/widened

writes ``runs/widened/model.zip`` and the model's ``vecnormalize.pkl`` beside it, ready for ``arm-nav train
--resume runs/widened/model.zip``. The new inputs start with zero weights (``features.with_link1_frame``), so
a fine-tune from the copy and one from the original start from the same policy: the research log's
ablation of link 1's features. Nothing is overwritten without ``--force``.
"""

from __future__ import annotations

import argparse
import shutil
from collections.abc import Sequence
from pathlib import Path

from arm_nav_harness.outputs import OutputPathError, check_writable, write_atomically
from arm_nav_train.features import with_link1_frame
from arm_nav_train.policy import MODEL_FILE, NORMALIZATION_FILE, _model_in, _normalization_beside


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line and write the widened model."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", type=Path, help="a model.zip, a run folder, or an rl-zoo3 run folder")
    parser.add_argument("out", type=Path, help="the folder to write model.zip (and vecnormalize.pkl) into")
    parser.add_argument(
        "--turns", action="store_true", help="also the link1_turns inputs (blocked ways round)"
    )
    parser.add_argument(
        "--learning-rate", type=float, default=None, help="a constant learning rate for the copy's training"
    )
    parser.add_argument("--force", action="store_true", help="overwrite the files in OUT")
    args = parser.parse_args(argv)

    from stable_baselines3 import PPO

    path = _model_in(args.model) if args.model.is_dir() else args.model
    model = with_link1_frame(PPO.load(path, device="cpu"), turns=args.turns)
    # A resumed run keeps its checkpoint's rate; PPO.load rebuilds the schedule from this one.
    if args.learning_rate is not None:
        model.learning_rate = args.learning_rate
    stats = _normalization_beside(path)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        # Both files are checked before either is written, so a refusal leaves OUT as it was.
        for name in (MODEL_FILE, *([NORMALIZATION_FILE] if stats is not None else [])):
            check_writable(args.out / name, args.force)
        write_atomically(args.out / MODEL_FILE, lambda tmp: model.save(tmp), force=args.force)
        if stats is not None:
            write_atomically(
                args.out / NORMALIZATION_FILE, lambda tmp: shutil.copyfile(stats, tmp), force=args.force
            )
    except (OutputPathError, OSError) as error:
        raise SystemExit(f"widen_link1: {error}") from None
    print(f"{path} at {model.num_timesteps} steps, widened: {args.out / MODEL_FILE}")


if __name__ == "__main__":
    main()
