"""The functional core: the layouts' one declaration, the parameters, the state, and the pure batched
steps every env shell calls.

======================  =============================================================
module                  job
======================  =============================================================
:mod:`.layout`          every packed layout, declared once: constants, state and
                        scenario columns, observation entries, reward terms, info keys
:mod:`.validation`      checks of user input, each naming the field and the rule
:mod:`.params`          :class:`EnvParams` and :class:`RewardWeights`
:mod:`.state`           :class:`State` and :class:`ScenarioBatch`, values of N rows
:mod:`.kernels`         the compiled per-row kernels and the batched loops over them
:mod:`.functional`      ``initial``, ``step``, ``transition``, ``observation``, ``info``…
:mod:`.tables`          Markdown tables of the declaration, for docstrings and docs
======================  =============================================================

:class:`~arm_nav_env.TwoLinkArmObstaclesEnv` is a batch of one over these
functions and :class:`~arm_nav_env.TwoLinkArmObstaclesVectorEnv` a batch of N;
both step through :func:`step`, so the two agree by construction. Episode
metrics (path length, smallest clearance, cost, return) accumulate in the
state, so everything that runs episodes reads them from ``info``. Lengths in
m, times in s.
"""

from arm_nav_env.core import tables
from arm_nav_env.core.functional import (
    STEP_VALUES,
    Transition,
    info,
    info_measurements,
    info_row,
    initial,
    initial_at,
    initial_observed,
    observation,
    started,
    step,
    step_buffers,
    step_info,
    step_report,
    terminal,
    transition,
    truncated,
)
from arm_nav_env.core.kernels import start_rows, step_one
from arm_nav_env.core.layout import (
    ARM,
    ARM_SLOT,
    COLLISION,
    CONSTANT,
    INFO,
    OBSERVATION_HEAD,
    OBSERVATION_SLOT,
    OBSTACLE,
    REWARD,
    REWARD_ROWS,
    SINGULARITY,
    SUCCESS,
    TASK,
    TERMINATION_REASONS,
)
from arm_nav_env.core.params import (
    MAX_EPISODE_STEPS,
    MAX_LINK_LENGTH,
    MAX_OBSTACLE_SLOTS,
    REWARD_TERMS,
    EnvParams,
    RewardWeights,
    ScenarioSpec,
    as_params,
    env_default,
    params_of,
)
from arm_nav_env.core.state import ScenarioBatch, State, replace_rows, select_rows
from arm_nav_env.core.validation import (
    RESET_OPTIONS,
    boolean,
    real_array,
    real_number,
    reset_options,
    whole_number,
)

__all__ = [
    "ARM",
    "ARM_SLOT",
    "COLLISION",
    "CONSTANT",
    "INFO",
    "MAX_EPISODE_STEPS",
    "MAX_LINK_LENGTH",
    "MAX_OBSTACLE_SLOTS",
    "OBSERVATION_HEAD",
    "OBSERVATION_SLOT",
    "OBSTACLE",
    "RESET_OPTIONS",
    "REWARD",
    "REWARD_ROWS",
    "REWARD_TERMS",
    "SINGULARITY",
    "STEP_VALUES",
    "SUCCESS",
    "TASK",
    "TERMINATION_REASONS",
    "EnvParams",
    "RewardWeights",
    "ScenarioBatch",
    "ScenarioSpec",
    "State",
    "Transition",
    "as_params",
    "boolean",
    "env_default",
    "info",
    "info_measurements",
    "info_row",
    "initial",
    "initial_at",
    "initial_observed",
    "observation",
    "params_of",
    "real_array",
    "real_number",
    "replace_rows",
    "reset_options",
    "select_rows",
    "start_rows",
    "started",
    "step",
    "step_buffers",
    "step_info",
    "step_one",
    "step_report",
    "tables",
    "terminal",
    "transition",
    "truncated",
    "whole_number",
]
