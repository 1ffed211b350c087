"""``arm-nav scenarios``: a seeded scenario set of a family as JSON."""

from __future__ import annotations

import argparse


def scenarios_command(args: argparse.Namespace) -> None:
    """Write a seeded scenario set of ``args.family`` as JSON (the same set ``compare --family`` draws)."""
    from arm_nav_env.core import EnvParams
    from arm_nav_env.scenario import family_rng, scenarios_to_json
    from arm_nav_harness.outputs import write_text

    scenarios = EnvParams().draw([args.family] * args.count, family_rng(args.seed, args.family))
    write_text(args.out, scenarios_to_json(scenarios) + "\n", force=args.force)
    print(f"wrote {args.count} {args.family} scenarios to {args.out}")
