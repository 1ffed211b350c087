"""A learned feasibility gate: whether an episode has a collision-free way to its target, read from the
observation, and a policy that stands still where it sees none.

The shipped model was never taught that a target can be out of reach: where the planner proves that no
motion gets there (an obstacle within link 1's reach walls the arm in), it pushes on and collides. The
gate is a classifier trained on the planner's verdicts (:class:`arm_nav_baselines.Planner`: solvable, or
proved unsolvable or undecided, which count as *no planned path*). It reads only the entries of the
observation that an episode fixes (start, target, the obstacles), so its verdict holds for the whole
episode, and it calls no planner at run time: :class:`GatedPolicy` is a learned policy, not a hybrid.

The network: the problem is unchanged by a rotation about the base, so every position is turned into the
frame of link 1 at the start (θ1(0) along x). Each obstacle is read in that frame with what decides
whether it walls the arm in: its distance from the base against ``l1`` (within link 1's reach or not), its
angle from link 1 at the start and at the target pose, both links' clearances at both poses, its
clearance to the target. One network embeds each obstacle; the present ones are max- and mean-pooled
(Deep Sets) and read with the start and the target. Lengths are divided by the reach inside the network,
so the saved weights are the whole gate.

    arm-nav gate --out runs/gate --torch-threads 2
    arm-nav compare --policy ppo --policy ppo-gated --policy ppo-gated+filter
"""

from __future__ import annotations

import io
import json
import math
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

GATE_FILE = "gate.pt"
"""The gate's weights in a gate folder (``torch.save`` of a state dict)."""
CONFIG_FILE = "config.json"
"""The gate folder's record: the network's shape and arm, the threshold, the run's options and figures."""
TRAINING_FAMILIES = ("random", "clutter", "near-start", "unassumed")
"""The gate's training families: the shipped model's three (every scenario solvable: the gate must not stop
there) and ``unassumed``, the only one with scenarios that have no way through."""
HELD_OUT = ("tiny", "unassumed-wide")
"""Families no part of ``ppo-gated`` trains on or is chosen on (the shipped model's actor held out ``tiny``
and ``unassumed`` too)."""
TRAIN_SEED, VALIDATION_SEED = 27, 28
"""Seeds of the gate's training and validation sets (:func:`arm_nav_env.scenario.family_rng`); neither is
``arm-nav compare``'s."""


@dataclass
class Args:
    """Command-line options of ``python -m arm_nav_train.feasibility``."""

    out: Path = Path("runs/gate")
    """Gate folder: gate.pt, config.json, command.txt, evaluations.csv."""
    force: bool = False
    """Replace a gate folder that is not empty."""
    family: list[str] = field(default_factory=lambda: list(TRAINING_FAMILIES))
    """Families of the training and validation sets."""
    train_scenarios: int = 40000
    """Training scenarios (labelled by the planner) per family that lifts Assumption 1: those with scenarios
    that have no way through."""
    train_solvable_scenarios: int = 4000
    """Training scenarios per family that honours Assumption 1 (nearly all solvable)."""
    validation_scenarios: int = 5000
    """Validation scenarios (where the threshold is chosen) per family that lifts Assumption 1."""
    validation_solvable_scenarios: int = 1000
    """Validation scenarios per family that honours Assumption 1."""
    epochs: int = 40
    """Passes over the training set."""
    batch_size: int = 256
    """Scenarios per gradient step."""
    learning_rate: float = 1e-3
    """Adam's initial step size (cosine-decayed to 0)."""
    hidden: int = 128
    """Width of the per-obstacle network and of the reader."""
    features: str = "frame"
    """What the network reads: frame (the frame of link 1 at the start, and what walls the arm in) or raw
    (the fixed entries as they are: the ablation)."""
    seed: int = 0
    """Seed of the network and the sampling (the sets have their own: TRAIN_SEED, VALIDATION_SEED)."""
    torch_threads: int = 0
    """Torch CPU threads (0: torch's default); pin it to reproduce a run."""


def _problem(args: Args) -> str | None:
    from arm_nav_env.scenario import FAMILIES
    from arm_nav_train.options import first_problem, output_problem, seed_problem

    for name in ("train_scenarios", "train_solvable_scenarios", "validation_scenarios",
                 "validation_solvable_scenarios", "epochs", "batch_size", "hidden"):  # fmt: skip
        if getattr(args, name) < 1:
            return f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}"
    if args.torch_threads < 0:
        return f"--torch-threads must be >= 0, got {args.torch_threads}"
    if args.features not in ("frame", "raw"):
        return f"--features must be frame or raw, got {args.features!r}"
    if not (args.learning_rate > 0 and math.isfinite(args.learning_rate)):
        return f"--learning-rate must be finite and > 0, got {args.learning_rate}"
    for name in args.family:
        if name not in FAMILIES:
            return f"--family {name}: not a scenario family; known: {', '.join(sorted(FAMILIES))}"
        if name in HELD_OUT:
            return f"--family {name}: held out of the gate's training (HELD_OUT: {', '.join(HELD_OUT)})"
    if len(set(args.family)) != len(args.family):
        return f"--family: a family is given twice ({' '.join(args.family)})"
    return first_problem(lambda: seed_problem(args.seed), lambda: output_problem(args.out, args.force))


def parse_args(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.feasibility") -> Args:
    """:class:`Args` from the command line, checked before anything runs."""
    from arm_nav_train.options import parse_options

    return parse_options(
        Args, argv, prog=prog, description=__doc__.split("\n\n")[0], kinds={"out": Path}, problem=_problem
    )


# -- the network --------------------------------------------------------------------------------------


def _network_class() -> type:
    """:class:`FeasibilityNet`'s class, built on first use so that importing this module needs no torch."""
    import torch
    from torch import nn

    from arm_nav_env.observation import ARM_FIELDS, HEAD_SIZE, SLOT_FIELDS, TASK_FIELDS

    task = {name: len(ARM_FIELDS) + index for index, name in enumerate(TASK_FIELDS)}
    slot = {name: index for index, name in enumerate(SLOT_FIELDS)}

    def rotated(points: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
        """``points`` (..., 2) turned by ``−angle`` (into the frame whose x axis is at ``angle``)."""
        cos, sin = torch.cos(angle), torch.sin(angle)
        return torch.stack(
            (cos * points[..., 0] + sin * points[..., 1], cos * points[..., 1] - sin * points[..., 0]), -1
        )

    def segment_distance(point: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Distance from ``point`` to the segment ``ab`` (all (..., 2))."""
        ab = b - a
        along = (((point - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(1e-9)).clamp(0.0, 1.0)
        return torch.linalg.vector_norm(point - a - along[..., None] * ab, dim=-1)

    class FeasibilityNet(nn.Module):
        """The logit that an observation's episode has no planned way to its target (see the module).

        Args:
            max_obstacles: the env's observation slots.
            l1, l2: the arm's link lengths, m.
            hidden: width of the per-obstacle network and of the reader.
            features: ``"frame"`` (the frame of link 1 at the start and what walls the arm in, as the
                module says) or ``"raw"`` (the fixed entries as the observation has them, over the reach:
                the ablation that shows what the frame is worth).
        """

        SIZES = {"frame": (7, 20), "raw": (5, 3)}
        """Global and per-obstacle inputs of each kind of features."""

        def __init__(
            self, max_obstacles: int, l1: float, l2: float, hidden: int = 128, features: str = "frame"
        ) -> None:
            super().__init__()
            if features not in self.SIZES:
                raise ValueError(f"features must be one of {sorted(self.SIZES)}, got {features!r}")
            self.max_obstacles, self.l1, self.l2 = int(max_obstacles), float(l1), float(l2)
            self.hidden, self.kind = int(hidden), features
            self.reach = self.l1 + self.l2
            whole, each = self.SIZES[features]
            self.obstacle_net = nn.Sequential(
                nn.Linear(each, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()
            )
            self.reader = nn.Sequential(
                nn.Linear(whole + 2 * hidden, hidden), nn.ReLU(),
                nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1),
            )  # fmt: skip

        def theta1(self, points: torch.Tensor) -> torch.Tensor:
            """θ1 of the pose with the end-effector at ``points`` (..., 2): the paper's θ1(0)."""
            d = torch.linalg.vector_norm(points, dim=-1).clamp_min(1e-9)
            cos_shoulder = ((d * d + self.l1**2 - self.l2**2) / (2 * self.l1 * d)).clamp(-1.0, 1.0)
            return torch.atan2(points[..., 1], points[..., 0]) + torch.acos(cos_shoulder)

        def features(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            """``(global (N, G), per obstacle (N, K, F), present (N, K))`` from the episode's fixed entries
            (``G, F`` of :attr:`SIZES`)."""
            if self.kind == "raw":
                return self.raw_features(obs)
            start = obs[:, [task["start_x"], task["start_y"]]]
            target = obs[:, [task["target_x"], task["target_y"]]]
            at_start, at_target = self.theta1(start), self.theta1(target)
            reach = self.reach
            whole = torch.stack(
                (
                    torch.linalg.vector_norm(start, dim=-1) / reach,
                    torch.linalg.vector_norm(target, dim=-1) / reach,
                    torch.cos(at_target - at_start),
                    torch.sin(at_target - at_start),
                    obs[:, task["target_radius"]] / reach,
                    *(rotated(target, at_start) / reach).unbind(-1),
                ),
                -1,
            )
            slots = obs[:, HEAD_SIZE:].reshape(-1, self.max_obstacles, len(SLOT_FIELDS))
            present = slots[..., slot["present"]] > 0.5
            centre, radius = slots[..., [slot["x"], slot["y"]]], slots[..., slot["radius"]]
            from_base = torch.linalg.vector_norm(centre, dim=-1)
            angle = torch.atan2(centre[..., 1], centre[..., 0])
            a, b = at_start[:, None], at_target[:, None]
            elbow_start = self.l1 * torch.stack((torch.cos(a), torch.sin(a)), -1)
            elbow_target = self.l1 * torch.stack((torch.cos(b), torch.sin(b)), -1)
            base = torch.zeros_like(elbow_start)
            start_k, target_k = start[:, None].expand_as(elbow_start), target[:, None].expand_as(elbow_target)
            gap_target = torch.linalg.vector_norm(centre - target_k, dim=-1) - radius
            lengths = (
                torch.stack(
                    (
                        *rotated(centre, a).unbind(-1),
                        radius,
                        from_base,
                        from_base - radius - self.l1,  # < 0: within link 1's reach
                        from_base - radius,
                        torch.linalg.vector_norm(centre - start_k, dim=-1) - radius,
                        gap_target,
                        segment_distance(centre, base, elbow_start) - radius,  # link 1 at the start
                        segment_distance(centre, base, elbow_target) - radius,  # link 1 at the target
                        segment_distance(centre, elbow_start, start_k) - radius,  # link 2 at the start
                        segment_distance(centre, elbow_target, target_k) - radius,  # link 2 at the target
                        *rotated(centre - target_k, a).unbind(-1),
                    ),
                    -1,
                )
                / reach
            )
            angles = torch.stack(
                (
                    torch.cos(angle - a), torch.sin(angle - a), torch.cos(angle - b), torch.sin(angle - b),
                    torch.asin((radius / from_base.clamp_min(1e-6)).clamp(max=1.0)),
                    torch.exp(-gap_target.clamp_min(0.0)),
                ),
                -1,
            )  # fmt: skip
            return whole, torch.cat((lengths.clamp(-4.0, 4.0), angles), -1), present

        def raw_features(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            """Start, target and its radius; each obstacle's centre and radius; all over the reach."""
            fixed = [task[name] for name in ("start_x", "start_y", "target_x", "target_y", "target_radius")]
            slots = obs[:, HEAD_SIZE:].reshape(-1, self.max_obstacles, len(SLOT_FIELDS))
            each = slots[..., [slot["x"], slot["y"], slot["radius"]]] / self.reach
            return obs[:, fixed] / self.reach, each, slots[..., slot["present"]] > 0.5

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            whole, each, present = self.features(obs)
            embedded = self.obstacle_net(each)
            mask = present[..., None].to(embedded.dtype)
            mean = (embedded * mask).sum(1) / mask.sum(1).clamp_min(1.0)
            largest = (embedded * mask).amax(1)  # embeddings are >= 0 (ReLU): the max over the present ones
            return self.reader(torch.cat((whole, largest, mean), -1))[:, 0]

    return FeasibilityNet


_NETWORK: type | None = None


def feasibility_net(
    max_obstacles: int, l1: float, l2: float, hidden: int = 128, features: str = "frame"
) -> Any:
    """A new, untrained gate network (a ``torch.nn.Module``; see the module docstring)."""
    global _NETWORK
    if _NETWORK is None:
        _NETWORK = _network_class()
    return _NETWORK(max_obstacles, l1, l2, hidden, features)


# -- the labelled sets -----------------------------------------------------------------------------------


@dataclass
class LabelledSet:
    """Episodes' first observations, whether each has no planned path (1) or one (0), and its family."""

    observations: np.ndarray
    no_path: np.ndarray
    families: np.ndarray

    def __len__(self) -> int:
        return len(self.no_path)


def labelled_set(families: Sequence[str], counts: Sequence[int], seed: int) -> LabelledSet:
    """``counts[i]`` scenarios of ``families[i]`` from ``family_rng(seed, name)``, at the env's defaults, each
    labelled by the planner's verdict (:meth:`arm_nav_baselines.Planner.plan_all`)."""
    from arm_nav_baselines import Planner
    from arm_nav_env import core
    from arm_nav_env.core import EnvParams
    from arm_nav_env.scenario import family_rng

    params = EnvParams(enforce_assumption_1=False)
    planner = Planner(
        l1=params.l1, l2=params.l2, singularity_margin=params.singularity_margin, v_max=params.v_max
    )
    observations, no_path, names = [], [], []
    for name, count in zip(families, counts, strict=True):
        scenarios = params.draw([name] * count, family_rng(seed, name))
        plans = planner.plan_all(scenarios)
        observations.append(core.observation(params, core.initial_at(params, scenarios)))
        no_path.append(np.array([not plan.solvable for plan in plans], dtype=np.float32))
        names += [name] * count
    return LabelledSet(np.concatenate(observations), np.concatenate(no_path), np.array(names))


def set_counts(args: Args, validation: bool) -> list[int]:
    """Scenarios per family of ``--family`` in the training (or validation) set."""
    from arm_nav_env.scenario import FAMILIES

    lifted, honouring = (
        (args.validation_scenarios, args.validation_solvable_scenarios)
        if validation
        else (args.train_scenarios, args.train_solvable_scenarios)
    )
    return [honouring if FAMILIES[name].assumption_1 else lifted for name in args.family]


# -- fitting and choosing the threshold ------------------------------------------------------------------


def stop_probability(net: Any, observations: np.ndarray, batch: int = 8192) -> np.ndarray:
    """The gate's probability that each observation's episode has no way through, float64 ``(N,)``."""
    import torch

    out = []
    with torch.no_grad():
        for start in range(0, len(observations), batch):
            chunk = torch.as_tensor(np.asarray(observations[start : start + batch], dtype=np.float32))
            out.append(torch.sigmoid(net(chunk)).double().numpy())
    return np.concatenate(out) if out else np.zeros(0)


def rates(stop: np.ndarray, no_path: np.ndarray) -> dict[str, float]:
    """How a gate's stops ``stop`` (bool) meet the verdicts: the share of solvable episodes it stops on
    (success lost) and of those without a planned path it lets through (collisions risked), and how many
    of each kind there are."""
    solvable, blocked = no_path < 0.5, no_path >= 0.5
    return {
        "stops_on_solvable": float(stop[solvable].mean()) if solvable.any() else math.nan,
        "passes_unsolvable": float((~stop[blocked]).mean()) if blocked.any() else math.nan,
        "solvable": int(solvable.sum()),
        "unsolvable": int(blocked.sum()),
    }


def choose_threshold(probability: np.ndarray, no_path: np.ndarray) -> float:
    """The threshold on the validation set's probabilities with the fewest mistakes of both kinds together,
    each weighed by its kind's share (a solvable episode stopped and an unsolvable one let through cost the
    same); the middle of the best run of thresholds, so that neither edge decides it."""
    candidates = np.linspace(0.05, 0.95, 91)
    costs = []
    for threshold in candidates:
        measured = rates(probability > threshold, no_path)
        kinds = (measured["stops_on_solvable"], measured["passes_unsolvable"])
        costs.append(sum(0.0 if math.isnan(v) else v for v in kinds))
    best = np.flatnonzero(np.isclose(costs, min(costs)))
    return float(np.round(candidates[best[len(best) // 2]], 2))


def fit(args: Args, train: LabelledSet, validation: LabelledSet, log: Any = print) -> tuple[Any, list[dict]]:
    """A gate network fitted to ``train`` (binary cross-entropy, Adam, cosine decay), and a row per fifth
    epoch (and the last) of its loss and validation rates at the threshold 0.5."""
    import torch

    torch.manual_seed(args.seed)
    net = feasibility_net(_slots(train.observations), *_arm(), args.hidden, args.features)
    optimiser = torch.optim.Adam(net.parameters(), lr=args.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, args.epochs)
    inputs, labels = torch.as_tensor(train.observations), torch.as_tensor(train.no_path)
    generator = torch.Generator().manual_seed(args.seed)
    rows, began = [], time.perf_counter()
    for epoch in range(args.epochs):
        order, total = torch.randperm(len(train), generator=generator), 0.0
        net.train()
        for start in range(0, len(train), args.batch_size):
            batch = order[start : start + args.batch_size]
            loss = torch.nn.functional.binary_cross_entropy_with_logits(net(inputs[batch]), labels[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
        schedule.step()
        if epoch % 5 == 4 or epoch == args.epochs - 1:
            net.eval()
            measured = rates(stop_probability(net, validation.observations) > 0.5, validation.no_path)
            row = {"epoch": epoch + 1, "seconds": round(time.perf_counter() - began, 1),
                   "train_loss": total / len(train), **measured}  # fmt: skip
            rows.append(row)
            log(
                f"epoch {epoch + 1}: loss {row['train_loss']:.4f}, validation at 0.5: stops on "
                f"{measured['stops_on_solvable']:.2%} of solvable, lets {measured['passes_unsolvable']:.2%} "
                f"of unsolvable through ({row['seconds']:.0f} s)"
            )
    net.eval()
    return net, rows


def _slots(observations: np.ndarray) -> int:
    from arm_nav_env.observation import HEAD_SIZE, SLOT_FIELDS

    return (observations.shape[1] - HEAD_SIZE) // len(SLOT_FIELDS)


def _arm() -> tuple[float, float]:
    from arm_nav_env.core import EnvParams

    params = EnvParams()
    return params.l1, params.l2


# -- a gate folder ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Gate:
    """A trained gate: its network and the threshold above which it stops."""

    net: Any
    threshold: float

    def stops(self, observations: np.ndarray) -> np.ndarray:
        """Whether the gate stands each observation's arm still (bool ``(N,)``)."""
        return stop_probability(self.net, observations) > self.threshold


def save_gate(out: Path, gate: Gate, record: dict[str, Any]) -> None:
    """``gate.pt`` and ``config.json`` (the network's shape and arm, the threshold, ``record``) into ``out``,
    each written atomically."""
    import torch

    from arm_nav_harness.outputs import write_atomically, write_text

    net = gate.net
    config = {
        "network": {
            "max_obstacles": net.max_obstacles,
            "l1": net.l1,
            "l2": net.l2,
            "hidden": net.hidden,
            "features": net.kind,
        },
        "threshold": gate.threshold,
        **record,
    }
    weights = io.BytesIO()  # saved from memory, the file is the same bytes for the same weights
    torch.save(net.state_dict(), weights)
    write_atomically(out / GATE_FILE, lambda tmp: tmp.write_bytes(weights.getvalue()), force=True)
    write_text(out / CONFIG_FILE, json.dumps(config, indent=2, default=str) + "\n", force=True)


def load_gate(folder: str | Path) -> Gate:
    """The gate of a gate folder (``gate.pt`` beside ``config.json``); ``ValueError`` naming the file that is
    missing or cannot be read."""
    import torch

    folder = Path(folder)
    for name in (CONFIG_FILE, GATE_FILE):
        if not (folder / name).is_file():
            raise ValueError(f"no feasibility gate at {folder}: {name} is missing")
    try:
        config = json.loads((folder / CONFIG_FILE).read_text(encoding="utf-8"))
        shape, threshold = config["network"], float(config["threshold"])
        net = feasibility_net(
            shape["max_obstacles"], shape["l1"], shape["l2"], shape["hidden"], shape["features"]
        )
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(
            f"{folder / CONFIG_FILE} is not a gate's record ({type(error).__name__}: {error})"
        ) from None
    try:
        net.load_state_dict(torch.load(folder / GATE_FILE, map_location="cpu", weights_only=True))
    except Exception as error:  # torch raises many kinds for a truncated or foreign file
        raise ValueError(
            f"{folder / GATE_FILE} is not this gate's weights ({type(error).__name__}: {error})"
        ) from None
    net.eval()
    return Gate(net, threshold)


# -- the gated policy -------------------------------------------------------------------------------------

VERDICTS_KEPT = 100_000
"""Episodes whose verdict a gated policy keeps; past this many it forgets them all and asks again."""


def fixed_columns(max_obstacles: int) -> np.ndarray:
    """The observation's columns the gate reads: the task's entries and each slot's centre, radius and
    presence, all fixed for an episode."""
    from arm_nav_env.observation import HEAD_SIZE, SLOT_FIELDS, TASK_ENTRIES

    per_slot = [SLOT_FIELDS.index(name) for name in ("x", "y", "radius", "present")]
    slots = [HEAD_SIZE + len(SLOT_FIELDS) * k + i for k in range(max_obstacles) for i in per_slot]
    return np.array([*range(TASK_ENTRIES.start, TASK_ENTRIES.stop), *slots])


def _gated_policy_class() -> type:
    from arm_nav_baselines.policy import BatchedPolicy

    class GatedPolicy(BatchedPolicy):
        """``policy``'s actions where ``gate`` sees a way to the target, and standing still (zero) where it
        sees none: where no motion reaches the target, the safe answer is not to move.

        The gate reads only an episode's fixed entries (:func:`fixed_columns`), so each episode is asked
        once: its verdict is kept by those entries and reused at every later step.

        Args:
            policy: any policy with ``predict_batch`` (an SB3 model loaded by
                :func:`arm_nav_train.policy.load_policy`, the Lyapunov law, ...).
            gate: a :class:`Gate` (:func:`load_gate`).
        """

        def __init__(self, policy: Any, gate: Gate) -> None:
            from arm_nav_env.core.layout import observation_size

            expected = observation_size(gate.net.max_obstacles)
            shape = getattr(policy, "observation_shape", None)
            size = shape[-1] if shape else observation_size(policy.max_obstacles)
            if size != expected:
                raise ValueError(
                    f"the gate reads observations of {expected} entries ({gate.net.max_obstacles} obstacle "
                    f"slots), the policy {size}"
                )
            self.policy, self.gate, self.max_obstacles = policy, gate, gate.net.max_obstacles
            self.observation_shape = (expected,)
            self._columns = fixed_columns(gate.net.max_obstacles)
            self._verdicts: dict[bytes, bool] = {}

        def checked(self, observation: Any) -> np.ndarray:
            """The wrapped policy's check of ``observation``."""
            return self.policy.checked(observation)

        def stops(self, batch: np.ndarray) -> np.ndarray:
            """The gate's verdict for each row of ``batch``, asking it only about episodes not seen before."""
            if len(self._verdicts) > VERDICTS_KEPT:
                self._verdicts.clear()
            fixed = np.ascontiguousarray(batch[:, self._columns], dtype=np.float32)
            keys = [row.tobytes() for row in fixed]
            new = {key: row for row, key in enumerate(keys) if key not in self._verdicts}  # first row of each
            if new:
                verdicts = self.gate.stops(batch[list(new.values())])
                self._verdicts.update(zip(new, verdicts.tolist(), strict=True))
            return np.fromiter((self._verdicts[key] for key in keys), dtype=bool, count=len(keys))

        def predict_batch(
            self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
        ) -> tuple[np.ndarray, Any]:
            actions, state = self.policy.predict_batch(batch, state, episode_start, deterministic)
            actions = np.array(actions, dtype=np.float32)
            actions[self.stops(batch)] = 0.0
            return actions, state

    return GatedPolicy


def gated_policy(policy: Any, gate: Gate) -> Any:
    """``GatedPolicy(policy, gate)`` (see its class: built on first use, as it needs the baselines)."""
    return _gated_policy_class()(policy, gate)


# -- the command line --------------------------------------------------------------------------------------


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.feasibility") -> None:
    """Label the training and validation sets with the planner, fit the gate, choose its threshold on the
    validation set, and write the gate folder (built aside and moved into place when complete)."""
    from arm_nav_env.extras import require

    require("train", prog)
    args = parse_args(argv, prog)
    import torch

    from arm_nav_harness.outputs import output_folder, write_text
    from arm_nav_train.ppo import package_versions

    if args.torch_threads:
        torch.set_num_threads(args.torch_threads)
    began = time.perf_counter()
    train = labelled_set(args.family, set_counts(args, validation=False), TRAIN_SEED)
    validation = labelled_set(args.family, set_counts(args, validation=True), VALIDATION_SEED)
    labelled = time.perf_counter() - began
    print(
        f"labelled {len(train):,d} training and {len(validation):,d} validation scenarios in {labelled:.0f} s "
        f"({train.no_path.mean():.1%} and {validation.no_path.mean():.1%} without a planned path)"
    )
    net, rows = fit(args, train, validation)
    probability = stop_probability(net, validation.observations)
    threshold = choose_threshold(probability, validation.no_path)
    gate = Gate(net, threshold)
    per_family = {
        name: rates(
            probability[validation.families == name] > threshold,
            validation.no_path[validation.families == name],
        )
        for name in args.family
    }
    print(f"threshold {threshold}: " + "; ".join(
        f"{name} stops on {r['stops_on_solvable']:.2%} of solvable, lets {r['passes_unsolvable']:.2%} of unsolvable through"
        for name, r in per_family.items()
    ))  # fmt: skip
    record = {
        "args": {**asdict(args), "out": str(args.out)},
        "resolved": {
            "train_seed": TRAIN_SEED, "validation_seed": VALIDATION_SEED, "held_out": list(HELD_OUT),
            "torch_threads": torch.get_num_threads(), "labelling_seconds": round(labelled, 1),
            "seconds": round(time.perf_counter() - began, 1),
        },
        "validation": per_family,
        "versions": package_versions(),
    }  # fmt: skip
    with output_folder(args.out, args.force) as building:
        save_gate(building, gate, record)
        lines = ["epoch,seconds,train_loss,stops_on_solvable,passes_unsolvable"]
        lines += [",".join(str(row[key]) for key in lines[0].split(",")) for row in rows]
        write_text(building / "evaluations.csv", "\n".join(lines) + "\n", force=True)
        write_text(building / "command.txt", shlex.join([sys.executable, "-m", "arm_nav_train.feasibility",
                   *(sys.argv[1:] if argv is None else argv)]) + "\n", force=True)  # fmt: skip
    print(f"wrote {args.out} in {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
