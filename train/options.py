"""Command lines built from a dataclass of options: each field a flag, its docstring the help (cleanrl style)."""

from __future__ import annotations

import argparse
import ast
import inspect
import itertools
import re
from collections.abc import Callable
from dataclasses import fields
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


def parse_options(
    cls: type[T],
    argv: list[str] | None,
    *,
    prog: str,
    description: str,
    kinds: dict[str, Callable[[str], Any]] | None = None,
    problem: Callable[[T], str | None] | None = None,
) -> T:
    """``cls`` built from the command line; ``problem(options)`` names what is wrong, if anything.

    Booleans become ``--flag/--no-flag``, ``env_kwargs`` the repeatable ``--env-kwarg KEY=VALUE``
    (YAML values), list fields a repeatable flag; ``kinds`` gives a field's parser where its default
    does not (``None`` defaults). A bad value exits with argparse's one-line error.
    """
    docs = field_docs(cls)
    parser = argparse.ArgumentParser(prog=prog, description=description)
    defaults = cls()
    for item in fields(cls):  # type: ignore[arg-type]
        flag = "--" + item.name.replace("_", "-")
        default = getattr(defaults, item.name)
        if item.name == "env_kwargs":
            parser.add_argument(
                "--env-kwarg", dest="env_kwargs", action="append", default=[], metavar="KEY=VALUE",
                help=docs[item.name],
            )  # fmt: skip
        elif isinstance(default, bool):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=default, help=docs[item.name]
            )
        elif isinstance(default, list | tuple):
            parser.add_argument(
                flag, dest=item.name, action="append", default=None,
                help=f"{docs[item.name]} (repeatable; default: {' '.join(map(str, default))})",
            )  # fmt: skip
        else:
            kind = (kinds or {}).get(item.name, type(default))
            parser.add_argument(
                flag, type=kind, default=default, help=f"{docs[item.name]} (default: {default})"
            )
    values = vars(parser.parse_args(argv))
    if "env_kwargs" in values:
        env_kwargs = {}
        for pair in values["env_kwargs"]:
            key, sep, text = pair.partition("=")
            if not sep or not key:
                parser.error(f"--env-kwarg needs KEY=VALUE, got {pair!r}")
            try:
                env_kwargs[key] = yaml_value(text)
            except argparse.ArgumentTypeError as error:
                parser.error(f"--env-kwarg {key}: {error}")
        values["env_kwargs"] = env_kwargs
    for item in fields(cls):  # type: ignore[arg-type]
        if values.get(item.name, 0) is None and isinstance(getattr(defaults, item.name), list | tuple):
            values[item.name] = type(getattr(defaults, item.name))(getattr(defaults, item.name))
    options = cls(**values)
    message = problem(options) if problem is not None else None
    if message:
        parser.error(message)
    return options


def field_docs(cls: type) -> dict[str, str]:
    """Each field's docstring, read from the class's source."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, following in itertools.pairwise(body):
        if isinstance(node, ast.AnnAssign) and isinstance(following, ast.Expr):
            text = " ".join(str(following.value.value).split()).replace("``", "")  # type: ignore[attr-defined]
            docs[node.target.id] = text  # type: ignore[union-attr]
    return docs


def output_problem(out: Path, force: bool) -> str | None:
    """The refusal of an ``--out`` that exists and is not empty without ``--force`` (nothing a user wrote is
    lost), or that cannot or must not be written (:func:`arm_nav_harness.outputs.check_output_folder`)."""
    from arm_nav_harness.outputs import OutputExistsError, OutputPathError, check_output_folder

    try:
        check_output_folder(out, force)
    except OutputExistsError:
        return f"--out {out} already exists and is not empty; pass --force to reuse it"
    except OutputPathError as error:
        return f"--out: {error}"
    return None


_NUMBER = re.compile(
    r"^[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?$|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$"
)


@cache
def _number_loader() -> type:
    """YAML 1.1's safe loader, reading ``1e300`` and ``5E-3`` as floats (1.1 wants a dot: ``1.0e300``)."""
    import yaml

    class NumberLoader(yaml.SafeLoader):
        pass

    NumberLoader.add_implicit_resolver("tag:yaml.org,2002:float", _NUMBER, list("-+0123456789."))
    return NumberLoader


def yaml_value(text: str) -> Any:
    """A ``--env-kwarg`` value: YAML, with exponents without a dot read as numbers; a bad one named."""
    import yaml

    try:
        return yaml.load(text, Loader=_number_loader())  # a SafeLoader subclass: safe
    except yaml.YAMLError as error:
        raise argparse.ArgumentTypeError(
            f"not a YAML value: {text!r} ({str(error).splitlines()[0]})"
        ) from None


SEED_LIMIT = 2**32
"""Seeds lie in ``[0, 2**32)``: numpy's legacy seeding, which SB3 calls, takes no more."""


def seed_problem(seed: int) -> str | None:
    """The refusal of a seed numpy, torch and SB3 cannot all take."""
    if not 0 <= seed < SEED_LIMIT:
        return f"--seed must lie in [0, 2**32), got {seed}"
    return None


def device_problem(device: str) -> str | None:
    """The refusal of a string that is not a torch device (``cpu``, ``cuda``, ``cuda:1``, ``mps``, ``auto``)."""
    if device == "auto":
        return None
    import torch

    try:
        torch.device(device)
    except (RuntimeError, ValueError) as error:
        return f"--device {device}: not a torch device ({str(error).splitlines()[0]})"
    return None


def hyperparams_problem(path: Path, env_id: str) -> str | None:
    """The refusal of a hyperparameter file that cannot be read, is not zoo-format YAML or lacks ``env_id``."""
    from arm_nav_train.ppo import load_hyperparams

    path = Path(path)
    if not path.is_file():
        return f"--hyperparams {path}: {'a folder, not a file' if path.is_dir() else 'no such file'}"
    try:
        load_hyperparams(path, env_id)
    except KeyError as error:
        return f"--hyperparams {path}: {error.args[0]}"
    except Exception as error:  # YAML, encoding, a policy_kwargs string that does not evaluate ...
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        return f"--hyperparams {path}: not a zoo-format hyperparameter file ({reason})"
    return None


def thread_count_problem(value: Any) -> str | None:
    """The refusal of a vector env ``num_threads`` outside ``1 … numba's thread pool``."""
    import numba

    limit = numba.config.NUMBA_NUM_THREADS
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= limit:
        return (
            f"--env-kwarg num_threads must be a whole number in [1, {limit}] (numba's threads), got {value!r}"
        )
    return None


def env_kwargs_problem(
    env_kwargs: dict[str, Any], vector_only: tuple[str, ...] = (), flag: str = "--env-kwarg"
) -> str | None:
    """The refusal of ``--env-kwarg`` entries that the env would refuse (unknown keys, bad values), with
    ``vector_only`` keys (the vector env's own arguments) checked apart; ``flag`` names where they came from."""
    from dataclasses import fields as dataclass_fields

    from arm_nav_env.core import EnvParams

    known = {item.name for item in dataclass_fields(EnvParams)} | set(vector_only)
    for key in env_kwargs:
        if key not in known:
            return f"--env-kwarg {key}=...: not an env argument; known: {', '.join(sorted(known))}"
    if "num_threads" in vector_only and "num_threads" in env_kwargs:
        problem = thread_count_problem(env_kwargs["num_threads"])
        if problem:
            return problem
    try:
        EnvParams(**{k: v for k, v in env_kwargs.items() if k not in vector_only})
    except (TypeError, ValueError, OverflowError) as error:
        return f"{flag}: {error}"
    return None


def checkpoint_problem(path: Path) -> str | None:
    """The refusal of a ``--resume`` that is not an SB3 checkpoint zip (one holding SB3's ``data``)."""
    import zipfile

    path = Path(path)
    if not path.is_file():
        return f"--resume {path}: {'a folder, not a checkpoint file' if path.is_dir() else 'no such checkpoint file'}"
    try:
        with zipfile.ZipFile(path) as archive:
            readable = "data" in archive.namelist()
    except (zipfile.BadZipFile, OSError):
        readable = False
    if not readable:
        return f"--resume {path}: not an SB3 checkpoint (a zip holding SB3's data)"
    return None


def minimum_problem(*checks: tuple[str, int | None, int]) -> str | None:
    """The refusal of the first ``(flag, value, minimum)`` whose value (``None``: not given) is below its
    minimum."""
    for flag, value, minimum in checks:
        if value is not None and value < minimum:
            return f"{flag} must be >= {minimum}, got {value}"
    return None


def first_problem(*problems: Callable[[], str | None]) -> str | None:
    """The first message of ``problems`` (each run only if those before it found nothing)."""
    for problem in problems:
        message = problem()
        if message:
            return message
    return None
