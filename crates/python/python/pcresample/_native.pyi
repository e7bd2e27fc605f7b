"""Type stubs of the extension module under pcresample (use the package's functions:
they convert inputs, fill in defaults and document every argument)."""

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

Progress = Optional[Callable[[float], Any]]
Options = Dict[str, Any]

class Engine:
    """An opened device: a GPU context with its compiled kernels, or the CPU path."""

    def __init__(self, device: str) -> None: ...
    @property
    def description(self) -> str: ...
    @property
    def kind(self) -> str: ...

def resample(
    engine: Engine,
    xyz: npt.NDArray[np.floating[Any]],
    options: Options,
    attributes: Sequence[Tuple[npt.NDArray[np.float32], float]],
    progress: Progress = None,
) -> Dict[str, Any]: ...
def denoise(
    engine: Engine, xyz: npt.NDArray[np.floating[Any]], options: Options, progress: Progress = None
) -> Tuple[npt.NDArray[np.float64], float]: ...
def graph(
    engine: Engine, xyz: npt.NDArray[np.floating[Any]], options: Options
) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.int32], npt.NDArray[np.float32], float]: ...
def evaluate(
    engine: Engine,
    xyz: npt.NDArray[np.floating[Any]],
    methods: Sequence[str],
    count: int,
    seed: int,
    trials: int,
    progress: Progress = None,
) -> List[Dict[str, Any]]: ...
def measure(
    xyz: npt.NDArray[np.floating[Any]], indices: npt.NDArray[np.int64], seed: int, trials: int
) -> Dict[str, Any]: ...
def methods() -> List[str]: ...
def gpu_engines_opened() -> int: ...
def read(
    path: str, strict: bool = False, columns: Optional[Sequence[str]] = None, progress: Progress = None
) -> Tuple[npt.NDArray[np.float64], List[Tuple[str, npt.NDArray[Any]]], str, int]: ...
def write(
    path: str,
    xyz: npt.NDArray[np.floating[Any]],
    columns: Sequence[Tuple[str, npt.NDArray[Any]]],
    indices: Optional[npt.NDArray[np.int64]] = None,
    source: Optional[str] = None,
) -> None: ...
