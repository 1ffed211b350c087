"""``arm-nav scenarios``: a seeded random scenario set as JSON."""

from __future__ import annotations

import argparse

import numpy as np


def scenarios_command(args: argparse.Namespace) -> None:
    """Write a seeded random scenario set as JSON."""
    from arm_nav_env.core import EnvParams
    from arm_nav_env.files import write_text
    from arm_nav_env.scenario import scenarios_to_json

    scenarios = EnvParams().draw(["random"] * args.count, np.random.default_rng(args.seed))
    write_text(args.out, scenarios_to_json(scenarios) + "\n", force=args.force)
    print(f"wrote {args.count} scenarios to {args.out}")
