"""Type stubs of the native module ``explorer_gym._explorer`` (Rust, PyO3)."""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
#: Name of the renderer built in, or None.
RENDERER: str | None
#: ``(height, width, channels)`` of a rendered frame.
FRAME_SHAPE: tuple[int, int, int]

class Env:
    """One Explorer game (Rust). Bad arguments raise ValueError."""

    def __init__(
        self,
        level: int = 0,
        reward: str = "facing",
        obs: str = "paper",
        bodies: str = "table1",
        collision: str = "swept",
        track_end_cycles: int | None = None,
        spawn_distance: tuple[float, float] | None = None,
        render: bool = False,
    ) -> None: ...
    def reset(
        self,
        seed: int | None = None,
        initial: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], float | None]
        | None = None,
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, a0: float, a1: float
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def render(self) -> npt.NDArray[np.uint8]: ...
    def state(self) -> dict[str, Any]: ...
    def __copy__(self) -> Env: ...
    def __deepcopy__(self, memo: Any) -> Env: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def obs_bounds(self) -> tuple[list[float], list[float]]: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def tau(self) -> float: ...
    @property
    def config(self) -> str: ...

class VecEnv:
    """A batch of Explorer games (Rust), same-step autoreset."""

    def __init__(
        self,
        num_envs: int,
        seed: int = 0,
        threads: int = 1,
        level: int = 0,
        reward: str = "facing",
        obs: str = "paper",
        bodies: str = "table1",
        collision: str = "swept",
        track_end_cycles: int | None = None,
        spawn_distance: tuple[float, float] | None = None,
    ) -> None: ...
    def reset(self, seed: int | None = None) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, Any],
    ]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def threads(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def obs_bounds(self) -> tuple[list[float], list[float]]: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def config(self) -> str: ...

# The experiment protocol (explorer_protocol), for explorer_gym.ray_experiment.
def prepare_experiment(out: str, options: str) -> list[str]: ...
def cell_status(out: str, key: str) -> str: ...
def run_cell(out: str, key: str) -> str: ...
def run_cells(
    out: str, keys: list[str] | None = None, jobs: int = 1
) -> tuple[int, list[tuple[str, str]]]: ...
def write_report(out: str) -> tuple[list[str], list[str]]: ...
