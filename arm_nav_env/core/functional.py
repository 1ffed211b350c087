"""The functional core, shaped like Gymnasium's ``FuncEnv``: pure batched steps over :class:`State` values.

:func:`initial` builds a state for N scenarios; :func:`step` advances it by
one control step and gives the new observation and info in one compiled pass
(both shells call it: the single env is a batch of one); :func:`transition`,
:func:`observation`, :func:`info`, :func:`terminal` and :func:`truncated` are
its parts, each a pure function. Every function returns new arrays and never
writes into its arguments.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from arm_nav_env.compiled import run_rows
from arm_nav_env.core import kernels
from arm_nav_env.core.layout import ARM, INFO, REWARD, REWARD_ROWS, SUCCESS, TASK, TERMINATION_REASONS
from arm_nav_env.core.params import REWARD_TERMS, EnvParams
from arm_nav_env.core.state import ScenarioBatch, State
from arm_nav_env.core.validation import checked_actions, refuse_non_finite
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]
_A, _T = ARM.index, TASK.index


def initial(params: EnvParams, specs: Sequence[Any], rng: np.random.Generator) -> State:
    """A state of ``len(specs)`` arms at their scenarios' starts, with the paper's θ1(0), θ2(0).

    Each spec is ``"random"``, a family, a mixture, a preset name or a
    :class:`Scenario`; all are validated before anything is drawn, and a bad
    one raises ``ValueError`` naming its index. Random scenarios are drawn
    together from ``rng``.
    """
    return initial_observed(params, specs, rng)[0]


def initial_observed(
    params: EnvParams, specs: Sequence[Any], rng: np.random.Generator
) -> tuple[State, NDArray[np.float32], Array]:
    """:func:`initial`, with the state's :func:`observation` and :func:`info_measurements` (:func:`started`)."""
    resolved, by_object = [], {}  # one spec repeated (a vector env's reset, its autoreset pool) resolves once
    for index, spec in enumerate(specs):
        if id(spec) not in by_object:
            where = "scenario" if len(specs) == 1 else f"scenario[{index}]"
            by_object[id(spec)] = params.resolve(spec, where)
        resolved.append(by_object[id(spec)])
    return started(params, params.draw(resolved, rng))


def initial_at(params: EnvParams, scenarios: Sequence[Scenario]) -> State:
    """A state of arms at the starts of ``scenarios``, which :meth:`EnvParams.resolve` has validated."""
    return started(params, scenarios)[0]


def started(params: EnvParams, scenarios: Sequence[Scenario]) -> tuple[State, NDArray[np.float32], Array]:
    """:func:`initial_at`, with the state's :func:`observation` and :func:`info_measurements`, in one
    compiled pass (what a reset needs)."""
    batch = ScenarioBatch.of(scenarios, params.max_obstacles)
    n = len(scenarios)
    arm = np.zeros((n, ARM.size + kernels.ARM_SLOT_SIZE * params.max_obstacles))
    arm[:, _A.x], arm[:, _A.y] = batch.table[:, _T.start_x], batch.table[:, _T.start_y]
    arm[:, _A.distance] = batch.table[:, _T.start_distance]
    obs, measured = _observation_buffers(params, n)
    run_rows(kernels.start_rows, n, params.constants, batch.table, arm, True, obs, measured)
    arm[:, _A.min_clearance] = arm[:, _A.clearance]
    return State(tuple(scenarios), batch, arm), obs, measured


def _observation_buffers(params: EnvParams, n: int) -> tuple[NDArray[np.float32], Array]:
    return np.empty((n, params.observation_size), dtype=np.float32), np.empty((INFO.size, n))


def _observed(params: EnvParams, state: State) -> tuple[NDArray[np.float32], Array]:
    obs, measured = _observation_buffers(params, state.num_envs)
    run_rows(
        kernels.start_rows,
        state.num_envs,
        params.constants,
        state.batch.table,
        state.arm,
        False,
        obs,
        measured,
    )
    return obs, measured


@dataclass(frozen=True)
class Transition:
    """What one step rewards, per env (what it did is in the new state)."""

    rewards: Array
    """(REWARD_ROWS.size, N): the reward, then each weighted term (:data:`~.layout.REWARD_ROWS`); each step makes a
    new one."""

    @property
    def reward(self) -> Array:
        """(N,) the sum of the terms."""
        return self.rewards[REWARD_ROWS.index.reward]

    @property
    def terms(self) -> dict[str, Array]:
        """The weighted reward terms by their ``info`` key (``reward_<name>``), each ``(N,)``."""
        return {
            key: self.rewards[getattr(REWARD_ROWS.index, name)]
            for key, name in zip(REWARD_TERMS, REWARD.names, strict=True)
        }

    def row(self, row: int) -> list[float]:
        """Row ``row`` as Python floats: the reward, then each term in the order of ``REWARD_TERMS`` (the
        single env's reward and info entries)."""
        return self.rewards[:, row].tolist()


def transition(
    params: EnvParams, state: State, action: ArrayLike, name: str = "actions", *, threads: int | None = None
) -> tuple[State, Transition]:
    """Advance N arms by one control step of ``dt`` holding the normalised ``action`` ``(N, 2)``.

    Actions of norm above 1 are scaled to norm 1; a non-finite one raises
    ``ValueError`` naming its row (``name[row]``), and nothing changes. The
    end-effector moves on ``P + u t`` (the exact flow of system (1)); the
    step stops early at the first of: entering the target disk, reaching the
    singularity margin (both solved exactly on the segment), or the first
    contact of either link with an obstacle (exact continuous collision
    detection, :mod:`arm_nav_env.collision`). The reward and the episode
    metrics advance with it. Batches of
    :data:`~arm_nav_env.compiled.PARALLEL_MIN_ROWS` or more are split over
    ``threads`` threads (at most ``NUMBA_NUM_THREADS``; by default as many as
    ``numba.get_num_threads()``, which ``numba.set_num_threads`` sets).
    """
    actions = checked_actions(action, state.num_envs, name)
    arm, rewards = np.empty_like(state.arm), np.empty((REWARD_ROWS.size, state.num_envs))
    inputs = (params.constants, state.batch.table, state.arm, actions)
    refused = run_rows(kernels.transition_rows, state.num_envs, *inputs, arm, rewards, threads=threads)
    if any(refused):
        refuse_non_finite(actions, name)
    return State(state.scenarios, state.batch, arm), Transition(rewards)


def step(
    params: EnvParams, state: State, action: ArrayLike, name: str = "actions", *, threads: int | None = None
) -> tuple[State, Transition, NDArray[np.float32], Array]:
    """:func:`transition`, then the new state's :func:`observation` and :func:`info_measurements`, in one pass
    (``threads`` as there).

    The step both shells take; its results equal those of the separate functions.
    """
    actions = checked_actions(action, state.num_envs, name)
    n = state.num_envs
    arm, rewards = np.empty_like(state.arm), np.empty((REWARD_ROWS.size, n))
    obs, measured = np.empty((n, params.observation_size), dtype=np.float32), np.empty((INFO.size, n))
    inputs = (params.constants, state.batch.table, state.arm, actions)
    refused = run_rows(kernels.step_rows, n, *inputs, arm, rewards, obs, measured, threads=threads)
    if any(refused):
        refuse_non_finite(actions, name)
    return State(state.scenarios, state.batch, arm), Transition(rewards), obs, measured


STEP_VALUES = INFO.size + REWARD_ROWS.size
"""Rows of the ``values`` that :func:`~.kernels.step_one` (one env's step) writes: the :data:`~.layout.INFO`
entries, then :data:`~.layout.REWARD_ROWS`."""


_INFO_HEAD = "'is_success': outcome == SUCCESS, 'termination_code': outcome"
"""The first entries of every ``info``, from the outcome code (a Python int or an array of them). The code is
a number, not an object array of names that is all None while nothing has ended (TorchRL and Gymnasium's
vector wrappers turn info into arrays); the single env adds the name once the episode has ended."""


def _info_builder(keys: tuple[str, ...], reward_at: int | None) -> Any:
    """A function ``(values, outcome, steps)`` → ``info`` (or ``(reward, info)`` where ``values[reward_at]``
    is the reward), ``values`` being Python floats for ``keys``, generated from the declaration's names as
    dataclasses generate ``__init__``: a dict display of constant keys is built in one interpreter
    instruction, several times faster than filling a dict from ``zip`` (the single env's step is a few
    microseconds, and its info dict was the largest part). The keys come first as :func:`info` has them;
    ``termination_reason`` only once the episode has ended (a vectorised info never holds an all-None array)."""
    names = [f"v{i}" for i in range(len(keys) + (reward_at is not None))]
    keyed = [name for i, name in enumerate(names) if i != reward_at]
    entries = ", ".join(f"{key!r}: {name}" for key, name in zip(keys, keyed, strict=True))
    head = _INFO_HEAD
    reward = "" if reward_at is None else f"{names[reward_at]}, "
    source = (
        f"def build(values, outcome, steps):\n"
        f"    {', '.join(names)}, = values\n"
        f"    if outcome:\n"
        f"        return {reward}{{{head}, 'termination_reason': TERMINATION_REASONS[outcome], "
        f"'episode_steps': steps, {entries}}}\n"
        f"    return {reward}{{{head}, 'episode_steps': steps, {entries}}}\n"
    )
    namespace: dict[str, Any] = {"SUCCESS": SUCCESS, "TERMINATION_REASONS": TERMINATION_REASONS}
    exec(source, namespace)
    return namespace["build"]


_row_info = _info_builder(INFO.names, None)
step_info = _info_builder((*INFO.names, *REWARD_TERMS), INFO.size + REWARD_ROWS.index.reward)
step_info.__doc__ = """``(reward, info)`` of one env from the ``values`` of :func:`~.kernels.step_one` as a list
of Python floats (:func:`step_buffers`' layout), its outcome and steps: :func:`info_row`'s entries, then the
reward terms."""


def _batch_info_builder(with_terms: bool) -> Any:
    """A function ``(outcome, steps, measured[, rewards])`` → the ``info`` of N envs: :func:`info`'s entries as
    ``(N,)`` arrays (the rows of ``measured``, ``(INFO.size, N)``), then with ``with_terms`` the reward terms
    (rows of a :class:`Transition`'s ``rewards``), in the order :func:`_info_builder` gives. Generated as
    that one is: one dict display, and the rows unpacked at once (filling a dict from ``zip`` and merging
    it with the terms was most of a small batch's info)."""
    measured = [f"m{i}" for i in range(INFO.size)]
    rewards = [f"r{i}" for i in range(REWARD_ROWS.size)]
    entries = [f"{key!r}: {name}" for key, name in zip(INFO.names, measured, strict=True)]
    if with_terms:
        entries += [
            f"{key!r}: {rewards[getattr(REWARD_ROWS.index, name)]}"
            for key, name in zip(REWARD_TERMS, REWARD.names, strict=True)
        ]
    source = (
        f"def build(outcome, steps, measured{', rewards' if with_terms else ''}):\n"
        f"    {', '.join(measured)}, = measured\n"
        + (f"    {', '.join(rewards)}, = rewards\n" if with_terms else "")
        + f"    return {{{_INFO_HEAD}, 'episode_steps': steps, {', '.join(entries)}}}\n"
    )
    namespace: dict[str, Any] = {"SUCCESS": SUCCESS}
    exec(source, namespace)
    return namespace["build"]


_batch_info = _batch_info_builder(False)
_batch_step_info = _batch_info_builder(True)


def step_buffers() -> Array:
    """What :func:`~.kernels.step_one` writes the info measurements and reward rows into: one
    ``(STEP_VALUES, 1)`` array, so that the step passes it as one argument and one ``tolist()`` reads it."""
    return np.empty((STEP_VALUES, 1))


def observation(params: EnvParams, state: State) -> NDArray[np.float32]:
    """The observations ``(N, observation_size)`` float32 of ``state`` (:data:`~.layout.OBSERVATION_HEAD`,
    then :data:`~.layout.OBSERVATION_SLOT` per slot)."""
    return _observed(params, state)[0]


def terminal(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has ended in success, collision or singularity."""
    return _ended(state.arm[:, _A.outcome])


def truncated(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has reached ``max_episode_steps``."""
    return _out_of_time(params, state.arm[:, _A.steps])


def _ended(outcome: np.ndarray) -> NDArray[np.bool_]:
    return outcome != 0


def _out_of_time(params: EnvParams, steps: np.ndarray) -> NDArray[np.bool_]:
    if params.max_episode_steps is None:
        return np.zeros(len(steps), dtype=bool)
    return steps >= params.max_episode_steps


def info_measurements(params: EnvParams, state: State) -> Array:
    """The float entries of :func:`info`, rows in the order of :data:`~.layout.INFO`: ``(INFO.size, N)``."""
    return _observed(params, state)[1]


def info(params: EnvParams, state: State, measured: Array | None = None) -> dict[str, np.ndarray]:
    """The per-env measurements reported in ``info``, each a fresh ``(N,)`` array the caller may keep or change.

    The ``episode_*`` entries are the episode's metrics so far (the one
    accumulator every episode runner reads). ``measured``: the state's
    :func:`info_measurements` if already at hand (from :func:`step`).
    """
    if measured is None:
        measured = info_measurements(params, state)
    return _batch_info(state.outcome, state.steps, measured)


def step_report(
    params: EnvParams, state: State, transition: Transition, measured: Array
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], dict[str, np.ndarray]]:
    """:func:`terminal`, :func:`truncated` and :func:`info` of a state that :func:`step` gave, with the
    transition's reward terms in ``info`` (:attr:`Transition.terms`): what a vector env's step returns.
    Equal to calling them one by one, but each of the state's outcome and step columns is read once (strided
    reads of N rows were a twentieth of a step of 4,096 envs)."""
    outcome, steps = state.outcome, state.steps
    info = _batch_step_info(outcome, steps, measured, transition.rewards)
    return _ended(outcome), _out_of_time(params, steps), info


def info_row(params: EnvParams, state: State, row: int = 0, measured: Array | None = None) -> dict[str, Any]:
    """Row ``row`` of :func:`info` as Python scalars (what a single env returns); ``measured``: the
    state's :func:`info_measurements` if at hand."""
    if measured is None:
        obs, alone = _observation_buffers(params, 1)
        rows = slice(row, row + 1)
        kernels.start_rows(
            params.constants, state.batch.table[rows], state.arm[rows], False, obs, alone, 0, 1
        )
        row_measured = alone[:, 0]
    else:
        row_measured = measured[:, row]
    arm = state.arm[row, : ARM.size].tolist()  # one conversion, not one per entry
    return _row_info(row_measured.tolist(), int(arm[_A.outcome]), int(arm[_A.steps]))
