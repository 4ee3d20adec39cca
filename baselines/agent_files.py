"""A saved residual agent: its directory's files, writing them and loading them back.

``DIR`` holds ``model.zip`` (the SB3 model), ``vecnormalize.pkl`` (observation statistics,
if normalized) and ``residual.json`` (``ResidualConfig``: algo, scenario, env options, residual
settings). SB3 and torch are imported inside the functions that need them, so that importing
this module (and the command line) needs neither.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from baselines.algorithms import ALGORITHMS, algorithm_class
from baselines.files import describe_file, write_text, write_with
from baselines.residual import (
    AGENT_OBSERVATION_SIZE,
    RESIDUAL_ACTION_SIZE,
    ResidualPolicy,
    ResidualSettings,
)
from surface_finish_env.config import SetupConfig
from surface_finish_env.env import SurfaceFinishEnv
from surface_finish_env.scenarios import make_scenario_env

CONFIG_FILE = "residual.json"
MODEL_FILE = "model.zip"
NORMALIZATION_FILE = "vecnormalize.pkl"
FORMAT_VERSION = 1


class PolicyLoadError(ValueError):
    """A policy specification or a saved agent's files are invalid (the message says which
    file and why)."""


@dataclass(frozen=True)
class ResidualConfig:
    """What ``residual.json`` in a saved agent's directory holds."""

    algo: str  # one of baselines.algorithms.ALGORITHMS
    scenario: str  # the scenario it was trained on
    settings: ResidualSettings
    env_options: dict[str, Any]  # env keyword arguments on top of the scenario's (e.g. robot)
    normalized: bool  # whether vecnormalize.pkl holds observation statistics
    env_config: dict[str, Any] | None = None  # the resolved EnvConfig.to_dict(), by group
    format_version: int = FORMAT_VERSION

    def to_json(self) -> str:
        return json.dumps({**asdict(self), "settings": asdict(self.settings)}, indent=2) + "\n"

    @classmethod
    def from_json(cls, text: str) -> ResidualConfig:
        raw = json.loads(text)
        version = raw.get("format_version")
        if version != FORMAT_VERSION:
            raise ValueError(f"unsupported residual.json format_version {version!r}; "
                             f"this code reads {FORMAT_VERSION}")
        return cls(algo=raw["algo"], scenario=raw["scenario"],
                   settings=ResidualSettings(**raw["settings"]),
                   env_options=dict(raw["env_options"]), normalized=bool(raw["normalized"]),
                   env_config=raw.get("env_config"))

    @property
    def robot(self) -> str:
        """The robot the agent was trained with."""
        return str(self.env_options.get("robot", SetupConfig().robot))


def save_residual(out_dir: str | Path, model: Any, config: ResidualConfig,
                  normalizer: Any = None) -> Path:
    """Write ``model.zip``, ``residual.json`` and (if normalized) ``vecnormalize.pkl``, each
    atomically (a write cut short leaves the previous file)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if config.normalized != (normalizer is not None):
        raise ValueError("config.normalized must say whether a normalizer is saved")
    write_with(out / MODEL_FILE, model.save)
    if normalizer is not None:
        write_with(out / NORMALIZATION_FILE, lambda tmp: normalizer.save(str(tmp)))
    write_text(out / CONFIG_FILE, config.to_json())
    return out


def read_config(directory: str | Path) -> ResidualConfig:
    """The ``ResidualConfig`` of a saved agent; ``PolicyLoadError`` naming what is wrong."""
    root = Path(directory)
    path = root / CONFIG_FILE
    if not root.is_dir():
        raise PolicyLoadError(f"residual agent {root}: no such folder")
    if not path.is_file():
        raise PolicyLoadError(f"residual agent {root}: missing {CONFIG_FILE}")
    try:
        config = ResidualConfig.from_json(path.read_text())
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
        raise PolicyLoadError(f"residual agent {root}: invalid {CONFIG_FILE} "
                              f"({describe_file(path)}): {exc}") from exc
    if config.algo not in ALGORITHMS:
        raise PolicyLoadError(f"residual agent {root}: unknown algo {config.algo!r}; "
                              f"valid: {list(ALGORITHMS)}")
    return config


def load_residual_policy(
    directory: str | Path, scenario: str | None = None, render_mode: str | None = None,
    model_file: str = MODEL_FILE, robot: str | None = None, **env_kwargs: Any,
) -> tuple[SurfaceFinishEnv, ResidualPolicy]:
    """(env, policy) for a saved residual agent on ``scenario`` (default: the one it was
    trained on), with the robot and env options it was trained with. ``env`` is the plain
    ``SurfaceFinishEnv``; ``policy.predict`` gives the full env action.

    Raises ``PolicyLoadError`` on a missing or invalid directory, a model whose spaces are
    not the residual agent's, or a ``robot`` that contradicts the saved agent's.
    """
    root = Path(directory)
    config = read_config(root)
    if robot is not None and robot != config.robot:
        raise PolicyLoadError(f"residual agent {root} was trained on {config.robot}; it cannot "
                              f"drive {robot} (its base controller and observations are "
                              f"{config.robot}'s)")
    model_path = root / model_file
    if not model_path.is_file():
        raise PolicyLoadError(f"residual agent {root}: missing {model_file}")
    env = make_scenario_env(scenario or config.scenario, render_mode=render_mode,
                            **{**config.env_options, **env_kwargs})
    model = load_model(config.algo, model_path)
    normalizer = load_normalizer(root / NORMALIZATION_FILE) if config.normalized else None
    return env, ResidualPolicy(env, model, config.settings, normalizer)


def load_model(algo: str, path: Path) -> Any:
    """The SB3 model in ``path``, checked to have the residual agent's spaces."""
    try:
        model = algorithm_class(algo).load(path, device="cpu")
    except (zipfile.BadZipFile, KeyError, ValueError, EOFError, pickle.UnpicklingError,
            RuntimeError, AssertionError) as exc:  # SB3 asserts on a zip without its data
        raise PolicyLoadError(f"{path} is not a saved {algo.upper()} model "
                              f"({describe_file(path)}): {type(exc).__name__}: {exc}") from exc
    for name, expected in (("observation", (AGENT_OBSERVATION_SIZE,)),
                           ("action", (RESIDUAL_ACTION_SIZE,))):
        space = getattr(model, f"{name}_space", None)
        if space is None or tuple(space.shape) != expected:
            raise PolicyLoadError(f"{path}: the model's {name} space is "
                                  f"{None if space is None else space.shape}, not the residual "
                                  f"agent's {expected}")
    return model


def load_normalizer(path: Path):
    """The saved ``VecNormalize`` (frozen: ``training=False``), on a dummy env of the config."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if not path.is_file():
        raise PolicyLoadError(f"residual agent {path.parent}: missing {path.name}")
    venv = DummyVecEnv([lambda: _SpacesOnly()])
    try:
        normalizer = VecNormalize.load(str(path), venv)
    except (pickle.UnpicklingError, EOFError, AttributeError, ValueError, TypeError,
            ModuleNotFoundError) as exc:
        raise PolicyLoadError(f"{path} is not saved VecNormalize statistics "
                              f"({describe_file(path)}): {type(exc).__name__}: {exc}") from exc
    if normalizer.obs_rms is None or getattr(normalizer.obs_rms, "mean", np.zeros(0)).shape \
            != (AGENT_OBSERVATION_SIZE,):
        raise PolicyLoadError(f"{path}: observation statistics of the wrong size for the "
                              f"residual agent's ({AGENT_OBSERVATION_SIZE},) observation")
    normalizer.training = False
    return normalizer


class _SpacesOnly(gym.Env):
    """A stand-in with the agent's spaces, for loading ``VecNormalize`` without an env."""

    observation_space = spaces.Box(-np.inf, np.inf, shape=(AGENT_OBSERVATION_SIZE,),
                                   dtype=np.float32)
    action_space = spaces.Box(-1.0, 1.0, shape=(RESIDUAL_ACTION_SIZE,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(AGENT_OBSERVATION_SIZE, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(AGENT_OBSERVATION_SIZE, dtype=np.float32), 0.0, True, False, {}
