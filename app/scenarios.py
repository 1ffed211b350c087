"""``arm-nav scenarios``: a seeded scenario set of a family as JSON."""

from __future__ import annotations

import argparse


def scenarios_command(args: argparse.Namespace) -> None:
    """Write a seeded scenario set of ``args.family`` as JSON (the same set ``compare --family`` draws)."""
    from app.compare import family_rng
    from arm_nav_env.core import EnvParams
    from arm_nav_env.files import write_text
    from arm_nav_env.scenario import family, scenarios_to_json

    params = EnvParams()
    rng = family_rng(args.seed, args.family)
    if args.family == "random":
        scenarios = params.draw(["random"] * args.count, rng)
    else:
        scenarios = family(args.family).draw(
            rng, args.count, l1=params.l1, l2=params.l2, singularity_margin=params.singularity_margin
        )
    write_text(args.out, scenarios_to_json(scenarios) + "\n", force=args.force)
    print(f"wrote {args.count} {args.family} scenarios to {args.out}")
