"""Minari datasets of recorded episodes (:mod:`arm_nav_harness.recording`): written whole or not at all, read
back as a :class:`~arm_nav_harness.recording.Recording`.

A dataset lives where Minari looks for local datasets: ``root`` if given, else ``MINARI_DATASETS_PATH``,
else ``~/.minari/datasets``. It is built in a staging folder under that root and renamed into place
complete, so an interrupted run leaves no half-written dataset, and an existing one is replaced only with
``force``. Its environment spec is the env with the scenarios' arguments (``recover_environment()`` makes
the env the episodes ran in, family and all).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from arm_nav_harness.recording import Recording

ENV_ID = "TwoLinkArmObstacles-v0"
DATASET_ID = re.compile(r"^(?:[A-Za-z0-9_.-]+/)*[A-Za-z0-9_.-]+-v\d+$")
"""Minari's ids: ``(namespace/)(env_name/)dataset_name-vN``."""


def datasets_root(root: str | Path | None = None) -> Path:
    """The folder of local datasets: ``root``, else ``MINARI_DATASETS_PATH``, else Minari's default."""
    if root is not None:
        return Path(root)
    return Path(os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets")


@contextlib.contextmanager
def _minari_root(root: Path) -> Iterator[None]:
    """Minari reads its root from the environment on every call: point it at ``root`` for a while."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def dataset_problem(
    dataset_id: str, *, exists: bool, root: str | Path | None = None, force: bool = False
) -> str | None:
    """What is wrong with ``dataset_id`` for reading (``exists``) or writing under the root, as a message
    naming the id or the folder (writing: one that exists without ``force``, or cannot be made)."""
    from arm_nav_harness.outputs import OutputExistsError, OutputPathError, check_output_folder

    if not DATASET_ID.match(dataset_id):
        return f"{dataset_id!r} is not a Minari dataset id: (namespace/)(env/)name-vN, e.g. arm-nav/random/planner-v0"
    top = datasets_root(root)
    folder = top / dataset_id
    if exists:
        if not (folder / "data" / "metadata.json").is_file():
            return f"no Minari dataset {dataset_id!r} in {top} (set MINARI_DATASETS_PATH to its root)"
        return None
    try:
        check_output_folder(folder, force)  # names too long for the file system come out here
    except (OutputExistsError, OutputPathError) as error:
        return str(error)
    if top.is_symlink() and not top.exists():
        return f"{top} is a symlink to {os.readlink(top)}, which does not exist"
    return None


def write_dataset(
    recording: Recording,
    dataset_id: str,
    *,
    env_kwargs: dict[str, Any],
    root: str | Path | None = None,
    force: bool = False,
    algorithm_name: str,
    description: str,
    ref_min_score: float | None = None,
    ref_max_score: float | None = None,
) -> Path:
    """Write ``recording`` as the Minari dataset ``dataset_id`` under the root; returns its folder."""
    import importlib.metadata

    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer

    problem = dataset_problem(dataset_id, exists=False, root=root, force=force)
    if problem is not None:
        raise ValueError(problem)
    target_root = datasets_root(root)
    target_root.mkdir(parents=True, exist_ok=True)
    env = gym.make(ENV_ID, **env_kwargs)
    buffers = [
        EpisodeBuffer(
            id=index,
            observations=np.concatenate(
                (recording.observations[rows], recording.final_observations[index, None])
            ),
            actions=recording.actions[rows],
            rewards=recording.rewards[rows],
            terminations=_last_only(rows, bool(recording.terminated[index])),
            truncations=_last_only(rows, bool(recording.truncated[index])),
            infos={},
        )
        for index, rows in enumerate(recording.episode_rows())
    ]
    staging = Path(tempfile.mkdtemp(prefix=".arm-nav-staging-", dir=target_root))
    try:
        with _minari_root(staging), warnings.catch_warnings():
            # Minari's advice to name an e-mail, a code permalink and an evaluation env: none of them apply.
            warnings.filterwarnings("ignore", category=UserWarning, module="minari.utils")
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env, algorithm_name=algorithm_name, description=description,
                ref_min_score=ref_min_score, ref_max_score=ref_max_score,
                requirements=[f"arm-nav-env=={importlib.metadata.version('arm-nav-env')}"],
                author="arm-nav-env",
            )  # fmt: skip
        _move_into_place(staging, target_root, dataset_id)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        env.close()
    return target_root / dataset_id


def _last_only(rows: slice, value: bool) -> np.ndarray:
    flags = np.zeros(rows.stop - rows.start, dtype=bool)
    flags[-1] = value
    return flags


def _move_into_place(staging: Path, root: Path, dataset_id: str) -> None:
    """Rename the staged dataset to ``root/dataset_id``, making its namespaces (with Minari's metadata) first
    and setting an existing dataset aside only once the new one is complete."""
    from minari.namespace import create_namespace

    parts = dataset_id.split("/")
    for depth in range(1, len(parts)):
        namespace = "/".join(parts[:depth])
        if not (root / namespace).exists():
            with _minari_root(root):
                create_namespace(namespace)
    target = root / dataset_id
    target.parent.mkdir(parents=True, exist_ok=True)
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=".arm-nav-replaced-", dir=root))
        target.rename(old / "dataset")
    (staging / dataset_id).rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def load_dataset(dataset_id: str, root: str | Path | None = None) -> Any:
    """The ``minari.MinariDataset`` ``dataset_id`` under the root."""
    import minari

    problem = dataset_problem(dataset_id, exists=True, root=root)
    if problem is not None:
        raise ValueError(problem)
    with _minari_root(datasets_root(root)):
        return minari.load_dataset(dataset_id)


def read_dataset(dataset_id: str, root: str | Path | None = None) -> Recording:
    """Every episode of ``dataset_id`` as a :class:`Recording` (checked against the env's spaces)."""
    import gymnasium as gym

    dataset = load_dataset(dataset_id, root)
    env = gym.make(ENV_ID)
    if dataset.observation_space != env.observation_space or dataset.action_space != env.action_space:
        raise ValueError(
            f"Minari dataset {dataset_id!r}: its spaces ({dataset.observation_space}, {dataset.action_space}) "
            f"are not {ENV_ID}'s ({env.observation_space}, {env.action_space})"
        )
    episodes = list(dataset.iterate_episodes())
    if not episodes:
        raise ValueError(f"Minari dataset {dataset_id!r} holds no episodes")
    lengths = [len(episode.actions) for episode in episodes]
    return Recording(
        observations=np.concatenate([episode.observations[:-1] for episode in episodes]),
        actions=np.concatenate([episode.actions for episode in episodes]),
        rewards=np.concatenate([episode.rewards for episode in episodes]),
        episode=np.repeat(np.arange(len(episodes)), lengths),
        final_observations=np.stack([episode.observations[-1] for episode in episodes]),
        terminated=np.array([bool(episode.terminations[-1]) for episode in episodes]),
        truncated=np.array([bool(episode.truncations[-1]) for episode in episodes]),
    )
