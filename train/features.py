"""A permutation-invariant features extractor for SB3 policies: the obstacles as a set (Deep Sets).

An MLP on the flat observation must learn the same thing once per slot and sees
slots 6–8 empty in most scenarios; here one small network reads every obstacle
in the arm's frame (its offset from the end-effector and the elbow, both links'
clearances) and the slots are pooled by max and mean over the present ones, so
the policy does not depend on the order or the count of the obstacles. Scales
are fixed (lengths divided by the reach), so no statistics need to travel with a
model: ``PPO.load`` alone gives the trained policy.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from arm_nav_env.goal_env import GOAL_DEPENDENT
from arm_nav_env.observation import ARM_FIELDS, HEAD_SIZE, SLOT_FIELDS, TASK_FIELDS

_ARM = {name: index for index, name in enumerate(ARM_FIELDS)}
_TASK = {name: len(ARM_FIELDS) + index for index, name in enumerate(TASK_FIELDS)}
_SLOT = {name: index for index, name in enumerate(SLOT_FIELDS)}
OBSTACLE_FEATURES = 15
"""Inputs of the per-obstacle network (see :meth:`ObstacleSetExtractor.obstacle_features`)."""
LINK1_FEATURES = 5
"""Inputs added after those with ``link1_frame=True``: link 1's near field, away vector and frame."""
TURN_FEATURES = 3
"""Inputs added after those with ``link1_turns=True``: whether the obstacle blocks link 1's short and long way
round to the target's θ1, and which way the short one turns."""
NEAR_FIELD = 0.25
"""Length scale of the near-field features ``exp(−c / NEAR_FIELD)``, m."""
GOAL_FREE_HEAD = HEAD_SIZE - len(GOAL_DEPENDENT)
"""Head entries of the goal env's ``observation``."""


class ObstacleSetExtractor(BaseFeaturesExtractor):
    """The arm's fields, and max- and mean-pooled embeddings of the present obstacles.

    Args:
        observation_space: the env's (``19 + 7 * max_obstacles`` entries).
        reach: ``l1 + l2``, m; every length is divided by it.
        hidden: width of the per-obstacle network's two layers.
        link1_frame: also give the per-obstacle network link 1's near field and away vector and the
            centre in link 1's frame (:data:`LINK1_FEATURES` more inputs, after the others, so
            :func:`with_link1_frame` can widen a trained model without changing what it does).
        link1_turns: also (after those, and with them) whether each obstacle blocks link 1's turn to the
            target's θ1 the short way or the long way (``geometry.link1_blocked_turns``), and the short
            way's sense (+1 counter-clockwise): :data:`TURN_FEATURES` more inputs.
        l1: link 1's length, m (default half the reach), for ``link1_turns``.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        reach: float = 12.0,
        hidden: int = 128,
        link1_frame: bool = False,
        link1_turns: bool = False,
        l1: float | None = None,
    ) -> None:
        size = observation_space.shape[0]
        if (size - HEAD_SIZE) % len(SLOT_FIELDS) or size <= HEAD_SIZE:
            raise ValueError(f"observation of {size} entries is not 19 + 7 * max_obstacles")
        super().__init__(observation_space, HEAD_SIZE + 2 * hidden)
        self.max_obstacles = (size - HEAD_SIZE) // len(SLOT_FIELDS)
        self.reach = float(reach)
        self.link1_turns = bool(link1_turns)
        self.link1_frame = bool(link1_frame) or self.link1_turns
        self.l1 = self.reach / 2 if l1 is None else float(l1)
        inputs = (
            OBSTACLE_FEATURES
            + (LINK1_FEATURES if self.link1_frame else 0)
            + (TURN_FEATURES if self.link1_turns else 0)
        )
        self.obstacle_net = nn.Sequential(
            nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()
        )
        scale = torch.full((HEAD_SIZE,), self.reach)
        scale[[_ARM[name] for name in ARM_FIELDS if name.startswith(("cos", "sin", "target_direction"))]] = (
            1.0
        )
        # Derived from the reach, so not saved: models saved before it load unchanged.
        self.register_buffer("head_scale", scale, persistent=False)

    def arm_features(self, obs: torch.Tensor) -> torch.Tensor:
        """The 19 head fields with lengths in units of the reach."""
        return obs[:, :HEAD_SIZE] / self.head_scale

    def obstacle_features(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per slot ``(N, K, 15)`` features (``(N, K, 20)`` with ``link1_frame``) and the presence mask ``(N, K)``.

        Centre, radius; centre relative to the end-effector, the elbow and the
        target; the surface's distance to the end-effector; link 1's and link 2's
        clearance (link 2's also as a near-field ``exp(−c / 0.25 m)``) and link 2's
        away vector. With ``link1_frame``: link 1's near field, its away vector (unit, from
        the centre to link 1's closest point) and the centre along link 1 and to its left.
        Lengths are divided by the reach.
        """
        slots = obs[:, HEAD_SIZE:].reshape(-1, self.max_obstacles, len(SLOT_FIELDS))
        present = slots[..., _SLOT["present"]] > 0.5
        centre = slots[..., [_SLOT["x"], _SLOT["y"]]]
        radius = slots[..., _SLOT["radius"]]
        end = obs[:, None, [_ARM["end_effector_x"], _ARM["end_effector_y"]]]
        elbow = obs[:, None, [_ARM["elbow_x"], _ARM["elbow_y"]]]
        target = obs[:, None, [_TASK["target_x"], _TASK["target_y"]]]
        # Link 1 runs from the base (origin) to the elbow.
        along = ((centre * elbow).sum(-1) / (elbow * elbow).sum(-1).clamp_min(1e-9)).clamp(0.0, 1.0)
        link1 = torch.linalg.vector_norm(centre - along[..., None] * elbow, dim=-1) - radius
        link2 = slots[..., _SLOT["clearance"]]
        surface = torch.linalg.vector_norm(centre - end, dim=-1) - radius
        lengths = torch.cat(
            (
                centre,
                radius[..., None],
                centre - end,
                centre - elbow,
                centre - target,
                surface[..., None],
                link1[..., None],
                link2[..., None],
            ),
            dim=-1,
        )
        near = torch.exp(-link2.clamp_min(0.0) / NEAR_FIELD)[..., None]
        away = _unit(slots[..., [_SLOT["away_x"], _SLOT["away_y"]]])
        parts = [lengths.clamp(-4 * self.reach, 4 * self.reach) / self.reach, near, away]
        if self.link1_frame:
            # What turning θ1 sweeps: the obstacle along link 1 and to its left, in link 1's frame.
            direction = _unit(elbow)
            along_link = (centre * direction).sum(-1, keepdim=True)
            left_of_link = direction[..., :1] * centre[..., 1:] - direction[..., 1:] * centre[..., :1]
            parts += [
                torch.exp(-link1.clamp_min(0.0) / NEAR_FIELD)[..., None],
                _unit(along[..., None] * elbow - centre),
                torch.cat((along_link, left_of_link), dim=-1) / self.reach,
            ]
        if self.link1_turns:
            parts += self._turn_features(obs, centre, radius, present)
        return torch.cat(parts, dim=-1), present

    def _turn_features(
        self, obs: torch.Tensor, centre: torch.Tensor, radius: torch.Tensor, present: torch.Tensor
    ) -> list[torch.Tensor]:
        """Per slot: blocks the short way round, blocks the long way (0 for an empty slot), the short way's
        sense (±1)."""
        from arm_nav_env.geometry import link1_blocked_turns

        l1, l2 = self.l1, self.reach - self.l1
        theta1 = torch.atan2(obs[:, _ARM["sin_theta1"]], obs[:, _ARM["cos_theta1"]])
        tx, ty = obs[:, _TASK["target_x"]], obs[:, _TASK["target_y"]]
        # The target's θ1 on the env's branch (0 ≤ θ2 ≤ π), as kinematics.pose_scalar has it.
        distance = torch.hypot(tx, ty).clamp_min(1e-9)
        shoulder = ((distance * distance + l1 * l1 - l2 * l2) / (2.0 * l1 * distance)).clamp(-1.0, 1.0)
        target_theta1 = torch.atan2(ty, tx) + torch.arccos(shoulder)
        counter, clockwise = link1_blocked_turns(
            theta1[:, None], target_theta1[:, None], centre[..., 0], centre[..., 1], radius, l1, xp=torch
        )
        short_is_counter = torch.remainder(target_theta1 - theta1, 2 * torch.pi)[:, None] < torch.pi
        short = torch.where(short_is_counter, counter, clockwise) & present
        long = torch.where(short_is_counter, clockwise, counter) & present
        sense = torch.where(short_is_counter, 1.0, -1.0).expand_as(radius)
        return [short[..., None].to(obs.dtype), long[..., None].to(obs.dtype), sense[..., None].to(obs.dtype)]

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        features, present = self.obstacle_features(observations)
        embedded = self.obstacle_net(features)
        mask = present[..., None].to(embedded.dtype)
        count = mask.sum(1).clamp_min(1.0)
        mean = (embedded * mask).sum(1) / count
        # Embeddings are >= 0 (ReLU), so masking by 0 leaves the max over the present ones (0 if none).
        largest = (embedded * mask).amax(1)
        return torch.cat((self.arm_features(observations), largest, mean), dim=-1)


def _unit(vectors: torch.Tensor) -> torch.Tensor:
    """``vectors`` (last axis 2) scaled to length 1; zero vectors stay near zero."""
    return vectors / torch.linalg.vector_norm(vectors, dim=-1, keepdim=True).clamp_min(1e-6)


class GoalRelativeExtractor(BaseFeaturesExtractor):
    """The goal env's Dict observation at fixed scales, plus the goal-relative entries it leaves out.

    The Dict drops the flat observation's vector, distance and direction to the target, since HER
    relabels ``desired_goal`` alone; computed here from the two goals, they are right for every
    relabelled goal too. Lengths are divided by the reach, so no statistics travel with a model (train
    without VecNormalize: a zero vector must mean the goal is reached). Two near-field features,
    ``exp(−d / near)`` of the distance to the goal and of the singularity distance, give the networks
    the resolution of a 0.2 m target disk and a 0.25 m singularity margin on a 24 m workspace.

    Args:
        observation_space: the goal env's.
        reach: ``l1 + l2``, m.
        near: length scale of the near-field features, m.
    """

    def __init__(self, observation_space: gym.spaces.Dict, reach: float = 12.0, near: float = 0.25) -> None:
        from arm_nav_env.goal_env import goal_free_fields

        size = observation_space["observation"].shape[0]
        if (size - GOAL_FREE_HEAD) % len(SLOT_FIELDS) or size < GOAL_FREE_HEAD:
            raise ValueError(
                f"goal-free observation of {size} entries is not {GOAL_FREE_HEAD} + 7 * max_obstacles"
            )
        fields = goal_free_fields((size - GOAL_FREE_HEAD) // len(SLOT_FIELDS))
        super().__init__(observation_space, size + 11)
        self.reach, self.near = float(reach), float(near)
        # Lengths (the layout's unit "m") in units of the reach; derived, so not saved.
        scale = torch.tensor([self.reach if field.unit == "m" else 1.0 for field in fields])
        self.register_buffer("scale", scale, persistent=False)
        self.singularity = [field.name for field in fields].index("singularity_distance")

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        achieved, desired, rest = (
            observations["achieved_goal"],
            observations["desired_goal"],
            observations["observation"],
        )
        to_goal = desired - achieved
        distance = torch.linalg.vector_norm(to_goal, dim=-1, keepdim=True)
        singularity = rest[:, self.singularity : self.singularity + 1].clamp_min(0.0)
        return torch.cat(
            (
                rest / self.scale,
                achieved / self.reach,
                desired / self.reach,
                to_goal / self.reach,
                distance / self.reach,
                to_goal / distance.clamp_min(1e-6),
                torch.exp(-distance / self.near),
                torch.exp(-singularity / self.near),
            ),
            dim=-1,
        )


def with_link1_frame(model: Any, turns: bool = False) -> Any:
    """Give a loaded SB3 model on :class:`ObstacleSetExtractor` the ``link1_frame`` inputs (and with ``turns``
    the ``link1_turns`` ones), in place.

    The new inputs' weights start at zero, and so do their optimiser moments, so the widened model acts
    exactly as before (to float32 rounding) and training it goes on from where the model was: a fine-tune
    that also sees link 1's frame, against one that does not, from the same start.
    """
    kwargs = dict(model.policy_kwargs)
    extractor_kwargs = dict(kwargs.get("features_extractor_kwargs") or {})
    if kwargs.get("features_extractor_class") is not ObstacleSetExtractor:
        raise ValueError(
            f"model's features extractor is {kwargs.get('features_extractor_class')}, not ObstacleSetExtractor"
        )
    if extractor_kwargs.get("link1_frame"):
        raise ValueError("model already reads link 1's frame (features_extractor_kwargs link1_frame=True)")
    kwargs["features_extractor_kwargs"] = {
        **extractor_kwargs,
        "link1_frame": True,
        **({"link1_turns": True} if turns else {}),
    }
    old = model.policy
    new = model.policy_class(model.observation_space, model.action_space, model.lr_schedule, **kwargs).to(
        old.device
    )
    new.load_state_dict(
        {key: _zero_padded(value, new.state_dict()[key]) for key, value in old.state_dict().items()}
    )
    optimiser = old.optimizer.state_dict()
    indices = [index for group in optimiser["param_groups"] for index in group["params"]]
    moments = dict(zip(indices, new.parameters(), strict=True))
    for index, state in optimiser["state"].items():
        for name in ("exp_avg", "exp_avg_sq"):
            if name in state:
                state[name] = _zero_padded(state[name], moments[index])
    new.optimizer.load_state_dict(optimiser)
    model.policy, model.policy_kwargs = new, kwargs
    return model


def _zero_padded(value: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """``value`` with zero columns appended up to ``like``'s shape (unchanged where the shapes agree)."""
    if value.shape == like.shape:
        return value
    if value.ndim != 2 or value.shape[0] != like.shape[0] or value.shape[1] > like.shape[1]:
        raise ValueError(f"cannot widen a {tuple(value.shape)} tensor to {tuple(like.shape)}")
    padded = torch.zeros_like(like)
    padded[:, : value.shape[1]] = value
    return padded
