"""pcresample: feature-preserving resampling of 3D point clouds through graph signal
processing (Chen et al., "Fast Resampling of 3D Point Clouds via Graphs", IEEE TSP 2018),
on the GPU (wgpu) or the multithreaded CPU path. numpy in, numpy out::

    import numpy as np, pcresample
    xyz = np.random.default_rng(1).random((100_000, 3), dtype=np.float32)
    out = pcresample.resample(xyz, ratio=0.05)
    kept = xyz[out.indices]            # 5,000 points, contours first
    out.weights, out.scores, out.sigma, out.device, out.timings

Coordinates are any (N, 3) array of numbers: C-contiguous float32 or float64 arrays are
read in place, anything else (Fortran order, other dtypes, lists) is converted first.
Every computation runs without the GIL; Ctrl-C stops it and raises KeyboardInterrupt;
``progress=`` takes a callable that receives the fraction done (0 to 1) about 20 times a
second. A :class:`Pipeline` keeps its device between calls (a GPU compiles its kernels
once, when the pipeline opens it); the module's functions share one device per
``device`` string the same way.

Errors are :class:`Error` subclasses: :class:`InputError` (a ``ValueError`` with the bad
``row``), :class:`ParameterError` (``ValueError``), :class:`FileError` (``OSError``) and
:class:`DeviceError` (``RuntimeError``).
"""

from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._errors import DeviceError, Error, FileError, InputError, ParameterError

__version__: str = _native.__version__

__all__ = [
    "Pipeline",
    "Result",
    "resample",
    "score",
    "denoise",
    "graph",
    "read",
    "write",
    "eval",
    "measure",
    "METHODS",
    "Error",
    "InputError",
    "ParameterError",
    "FileError",
    "DeviceError",
]

#: The methods :func:`eval` compares, baselines first.
METHODS: Tuple[str, ...] = tuple(_native.methods())

Progress = Optional[Callable[[float], Any]]
Attributes = Optional[Mapping[str, Union[Any, Tuple[Any, float]]]]


def _points(xyz: Any) -> np.ndarray:
    """The coordinates as a C-contiguous, aligned (N, 3) float32 or float64 array: the
    array itself when it already is one (no copy), else a converted copy."""
    a = np.asarray(xyz)
    if a.dtype not in (np.float32, np.float64):
        if not (np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_) or np.iscomplexobj(a):
            raise ParameterError(f"xyz has dtype {a.dtype}: expected real numbers")
        a = a.astype(np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ParameterError(f"xyz has shape {a.shape}: expected (N, 3)")
    return np.require(a, requirements=["C", "A"])


def _indices(indices: Any) -> np.ndarray:
    """Row indices as a contiguous int64 array (checked against N by the native layer)."""
    a = np.asarray(indices)
    if a.size and not np.issubdtype(a.dtype, np.integer):
        raise ParameterError(f"indices have dtype {a.dtype}: expected integers")
    return np.ascontiguousarray(a.ravel(), dtype=np.int64)


def _signals(attributes: Attributes, n: int) -> List[Tuple[np.ndarray, float]]:
    """Each attribute's channels (a 1-D array is one channel, an (N, C) array C of them)
    with its weight."""
    out: List[Tuple[np.ndarray, float]] = []
    for name, value in (attributes or {}).items():
        values, weight = value if isinstance(value, tuple) else (value, 1.0)
        a = np.asarray(values, dtype=np.float32)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[0] != n:
            raise ParameterError(
                f"attribute {name!r} has shape {np.shape(values)}: expected ({n},) or ({n}, C)"
            )
        if not np.isfinite(weight):
            raise ParameterError(f"attribute {name!r} has weight {weight}: expected a finite number")
        for ch in range(a.shape[1]):
            out.append((np.ascontiguousarray(a[:, ch]), float(weight)))
    return out


def _options(
    ratio: Optional[float] = None,
    count: Optional[int] = None,
    filter: Optional[str] = None,
    graph: Optional[str] = None,
    sigma: Union[str, float, None] = "auto",
    sampler: Optional[str] = None,
    seed: int = 1,
    uniform_floor: Optional[float] = None,
    c: Optional[float] = None,
) -> Dict[str, Any]:
    if count is not None and (isinstance(count, bool) or int(count) != count or count < 1):
        raise ParameterError(f"count {count!r}: expected a positive integer")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ParameterError(f"seed {seed!r}: expected a non-negative integer")
    return {
        "ratio": None if ratio is None else float(ratio),
        "count": None if count is None else int(count),
        "filter": filter,
        "graph": graph,
        "sigma": None if sigma is None else str(sigma),
        "sampler": sampler,
        "seed": int(seed),
        "uniform_floor": None if uniform_floor is None else float(uniform_floor),
        "c": None if c is None else float(c),
    }


class Result:
    """What :func:`resample` returns.

    Attributes:
        indices: int64 (M,), the chosen points (rows of ``xyz``), in the sampler's order.
        weights: float32 (M,), each point's design weight (1 / its inclusion probability;
            for ``iid`` and ``systematic`` per draw: multiply by ``multiplicity``).
        multiplicity: uint32 (M,), how often each point was drawn (1 but for ``iid`` and
            ``systematic``).
        probability: float32 (M,), π_i of each chosen point.
        scores: float32 (N,), every point's filter score in input order.
        sigma: float, the graph's weight scale (0 when no graph was needed).
        graph: str, the graph the scores were computed on, e.g. "knn:24" (``graph="auto"``
            resolved to its k).
        device: str, where it ran, e.g. "CPU: 8 threads".
        timings: dict of seconds: "graph", "filter", "sample".
        draws: int, M.
    """

    __slots__ = (
        "indices",
        "weights",
        "multiplicity",
        "probability",
        "scores",
        "sigma",
        "graph",
        "device",
        "timings",
        "draws",
    )

    def __init__(self, out: Dict[str, Any]):
        for k in self.__slots__:
            setattr(self, k, out[k])

    def __len__(self) -> int:
        return len(self.indices)

    def __repr__(self) -> str:
        return (
            f"Result({len(self.indices)} of {len(self.scores)} points, sigma={self.sigma:.6g}, "
            f"device={self.device!r})"
        )


_ENGINES: Dict[str, Any] = {}


def _engine(device: str) -> Any:
    """The module's shared engine for `device` (opened on first use)."""
    if not isinstance(device, str):
        raise ParameterError(f"device {device!r}: expected 'auto', 'gpu' or 'cpu'")
    if device not in _ENGINES:
        _ENGINES[device] = _native.Engine(device)
    return _ENGINES[device]


class Pipeline:
    """A configured job on an opened device, for many calls: the device (a GPU context
    with its compiled kernels) opens once, here; later calls compile nothing.

    ``Pipeline(device="auto", **options)`` takes the options of :func:`resample` (ratio,
    count, filter, graph, sigma, sampler, seed, uniform_floor, c); ``run`` resamples,
    ``score`` scores with them.
    """

    def __init__(self, device: str = "auto", **options: Any):
        if not isinstance(device, str):
            raise ParameterError(f"device {device!r}: expected 'auto', 'gpu' or 'cpu'")
        self._options = _options(**options)
        self._engine = _native.Engine(device)

    @property
    def device(self) -> str:
        """Where it runs, e.g. "GPU: NVIDIA H100 (Vulkan)" or "CPU: 8 threads"."""
        return self._engine.description

    def run(self, xyz: Any, attributes: Attributes = None, progress: Progress = None) -> Result:
        """Resamples ``xyz`` (see :func:`resample`)."""
        a = _points(xyz)
        signals = _signals(attributes, len(a))
        return Result(_native.resample(self._engine, a, self._options, signals, progress))

    def score(self, xyz: Any, attributes: Attributes = None, progress: Progress = None) -> np.ndarray:
        """Every point's score (see :func:`score`), with this pipeline's filter and graph."""
        options = dict(self._options, ratio=1.0, count=None, seed=0)
        a = _points(xyz)
        signals = _signals(attributes, len(a))
        return _native.resample(self._engine, a, options, signals, progress)["scores"]

    def __repr__(self) -> str:
        return f"Pipeline(device={self.device!r}, options={self._options!r})"


def resample(
    xyz: Any,
    ratio: Optional[float] = None,
    count: Optional[int] = None,
    *,
    filter: Optional[str] = None,
    graph: Optional[str] = None,
    sigma: Union[str, float] = "auto",
    sampler: Optional[str] = None,
    seed: int = 1,
    uniform_floor: Optional[float] = None,
    attributes: Attributes = None,
    c: Optional[float] = None,
    device: str = "auto",
    progress: Progress = None,
) -> Result:
    """Keeps a feature-preserving subset of the points of ``xyz``; the same job, with the
    same defaults, as ``pcresample resample`` on the command line (the same seed keeps the
    same points).

    Args:
        xyz: (N, 3) coordinates (float32 or float64 C-contiguous arrays are read in place).
        ratio: share of the points to keep, in (0, 1] (default 0.05 when ``count`` is not
            given either).
        count: how many points to keep (M) instead of a ratio.
        filter: the scores: "covariance" (default; the graph-weighted local covariance's
            squared surface variation), "high-pass" (the default with ``attributes``:
            the squared local variation ‖x_i − Σ_j A_ij x_j‖²), "high-pass:1", "low-pass",
            "all-pass", "pairwise", "reference", "polynomial:h0,h1,..[@operator]",
            "polynomial-rv:...", "ideal-low-pass:B[,ORDER[,PROBES[,SEED]]]".
        graph: None (the filter's default: kNN with k = 30 for the covariance, k = 10 for
            the others), "knn:K", "radius:T[,MAX]" (T in the cloud's units) or "auto" (kNN
            with k chosen from the cloud: 24 where curvature dominates, 30 where noise
            does; as ``--graph auto``).
        sigma: the weights' scale, "auto" (the mean edge length) or a positive number.
        sampler: "blue-noise" (default; a score-weighted pool thinned by sample
            elimination, so the points spread evenly and gather at contours),
            "stratified" (a score-weighted draw spread along the grid's
            order), "distinct" (the paper's draw without replacement, progressive),
            "iid", "systematic", "top", "uniform".
        seed: the seed of every random number.
        uniform_floor: share of the uniform distribution mixed into π, 0 to 1 (default:
            the sampler's, 0.5 for blue-noise, 0.6 for stratified and 0 for the others).
        attributes: extra signals by name, each an (N,) or (N, C) array, optionally with a
            weight: ``{"rgb": (colours / 255, 0.5), "intensity": values}``.
        c: the paper's c, the coordinates' scale against the attributes (default 1).
        device: "auto" (a hardware GPU when one opens, else the CPU), "gpu" (any adapter,
            lavapipe included; an error without one) or "cpu".
        progress: a callable receiving the fraction done, 0 to 1.

    Returns:
        A :class:`Result` with ``indices`` (int64), ``weights``, ``scores``, ``sigma``,
        ``device`` and ``timings``.

    Raises:
        InputError: a NaN or infinite coordinate (``.row`` is the first such row).
        ParameterError: an option out of range or malformed.
        DeviceError: ``device="gpu"`` without an adapter.
    """
    options = _options(ratio, count, filter, graph, sigma, sampler, seed, uniform_floor, c)
    a = _points(xyz)
    signals = _signals(attributes, len(a))
    return Result(_native.resample(_engine(device), a, options, signals, progress))


def score(
    xyz: Any,
    *,
    filter: Optional[str] = None,
    graph: Optional[str] = None,
    sigma: Union[str, float] = "auto",
    attributes: Attributes = None,
    c: Optional[float] = None,
    device: str = "auto",
    progress: Progress = None,
) -> np.ndarray:
    """Every point's filter score, float32 (N,) in input order: what ``pcresample score``
    writes.

    Args:
        xyz: (N, 3) coordinates.
        filter: the filter, as for :func:`resample` (default "covariance", "high-pass"
            with ``attributes``).
        graph: None (the filter's default graph), "knn:K", "radius:T[,MAX]" or "auto".
        sigma: "auto" (the mean edge length) or a positive number.
        attributes: extra signals by name, as for :func:`resample`.
        c: the coordinates' scale against the attributes (default 1).
        device: "auto", "gpu" or "cpu".
        progress: a callable receiving the fraction done, 0 to 1.
    """
    options = _options(1.0, None, filter, graph, sigma, None, 0, None, c)
    a = _points(xyz)
    signals = _signals(attributes, len(a))
    return _native.resample(_engine(device), a, options, signals, progress)["scores"]


def denoise(
    xyz: Any,
    *,
    graph: Optional[str] = None,
    sigma: Union[str, float] = "auto",
    device: str = "auto",
    progress: Progress = None,
) -> np.ndarray:
    """The Haar low-pass denoised cloud ½ (I + D⁻¹W) X: float64 (N, 3) in the input's
    frame, what ``pcresample denoise`` writes.

    Args:
        xyz: (N, 3) coordinates.
        graph: None (kNN with k = 10, the command line's default), "auto", "knn:K" or
            "radius:T[,MAX]".
        sigma: "auto" (the mean edge length) or a positive number.
        device: "auto", "gpu" or "cpu".
        progress: a callable receiving the fraction done, 0 to 1.
    """
    options = _options(graph=graph, sigma=sigma)
    moved, _sigma = _native.denoise(_engine(device), _points(xyz), options, progress)
    return moved


def graph(
    xyz: Any,
    *,
    graph: Optional[str] = None,
    sigma: Union[str, float] = "auto",
    device: str = "auto",
) -> Any:
    """The weighted neighbour graph W_ij = exp(−‖x_i − x_j‖² / σ²) as a
    ``scipy.sparse.csr_matrix`` (N, N), rows in input order (needs scipy:
    ``pip install scipy``). The matrix's ``sigma`` attribute holds σ.

    Args:
        xyz: (N, 3) coordinates.
        graph: None (kNN with k = 10), "auto", "knn:K" or "radius:T[,MAX]".
        sigma: "auto" (the mean edge length) or a positive number.
        device: "auto", "gpu" or "cpu".
    """
    try:
        import scipy.sparse
    except ImportError as e:
        raise ImportError("pcresample.graph returns a scipy.sparse matrix: pip install scipy") from e
    a = _points(xyz)
    offsets, neighbours, weights, s = _native.graph(_engine(device), a, _options(graph=graph, sigma=sigma))
    m = scipy.sparse.csr_matrix((weights, neighbours, offsets), shape=(len(a), len(a)))
    m.sigma = s
    return m


def read(path: Any, *, strict: bool = False, columns: Optional[Sequence[str]] = None, progress: Progress = None) -> Dict[str, np.ndarray]:
    """Reads a point file (LAS, LAZ, COPC, PLY, PCD, XYZ/CSV/TXT, .f32) with every
    attribute: a dict with "xyz" (float64 (N, 3), LAS scaled and offset) and one array per
    other field, in the file's own type and order ("intensity", "red", ...).

    Args:
        path: the file (its format by extension).
        strict: reject points with a NaN or infinite coordinate (:class:`FileError`)
            instead of skipping them.
        columns: the column names of a text file without a header, e.g.
            ["x", "y", "z", "intensity"].
        progress: a callable receiving the fraction read, 0 to 1.
    """
    xyz, cols, _format, _skipped = _native.read(str(path), bool(strict), None if columns is None else list(columns), progress)
    out: Dict[str, np.ndarray] = {"xyz": xyz}
    for name, values in cols:
        out[name] = values
    return out


def write(
    path: Any,
    columns: Mapping[str, Any],
    indices: Any = None,
    *,
    source: Any = None,
) -> None:
    """Writes points to ``path``, the format by extension (.ply, .csv, .xyz, .txt, .las,
    .laz). The file appears whole or not at all (written to a temporary name, then
    renamed).

    Args:
        path: the output file.
        columns: a dict as :func:`read` returns: "xyz" (N, 3) and any 1-D arrays of N
            values (each written in its own type).
        indices: the rows to write, in this order (default: all).
        source: LAS/LAZ output only, and needed there: the LAS/LAZ file the points were
            read from (with the same coordinates). Its records are copied with every
            dimension byte for byte, and the columns it lacks (a "score", say) are added
            as extra bytes.
    """
    if "xyz" not in columns:
        raise ParameterError("columns has no 'xyz' entry ((N, 3) coordinates)")
    xyz = _points(columns["xyz"])
    rest = []
    for name, values in columns.items():
        if name == "xyz":
            continue
        a = np.ascontiguousarray(np.asarray(values))
        if a.ndim != 1:
            raise ParameterError(f"column {name!r} has shape {a.shape}: expected ({len(xyz)},)")
        if a.dtype == np.bool_:
            a = a.astype(np.uint8)
        rest.append((str(name), a))
    idx = None if indices is None else _indices(indices)
    _native.write(str(path), xyz, rest, idx, None if source is None else str(source))


def eval(
    xyz: Any,
    ratio: float = 0.05,
    count: Optional[int] = None,
    *,
    methods: Optional[Sequence[str]] = None,
    seed: int = 1,
    trials: int = 3,
    device: str = "cpu",
    progress: Progress = None,
) -> List[Dict[str, Any]]:
    """Compares samplers on ``xyz`` at the same M, as ``pcresample eval`` does: one dict
    per method with "method", "seconds", "kept", "chamfer_h" and "hausdorff95_h" (in
    units of the median nearest-neighbour spacing h), "feature_share" and
    "feature_ratio" (the share of kept points among the top 10% by surface variation,
    and its ratio to uniform's 0.10), "normal_deviation_deg", and ICP registration
    errors "icp_translation_h" and "icp_rotation_deg" as (median, min, max).

    Args:
        xyz: (N, 3) coordinates.
        ratio: the share of points every method keeps (M = round(N × ratio)).
        count: M itself, instead of ``ratio``.
        methods: names from :data:`METHODS` (default: all).
        seed: the seed of the samplers and of the ICP motions.
        trials: ICP trials per method.
        device: where the library's own methods run ("cpu" by default, as the command
            line; the baselines always run on the CPU).
        progress: a callable receiving the fraction of methods done, 0 to 1.
    """
    a = _points(xyz)
    if count is None:
        if not 0 < ratio <= 1:
            raise ParameterError(f"ratio {ratio!r}: must be in (0, 1]")
        count = max(1, round(len(a) * ratio))
    chosen = list(METHODS if methods is None else methods)
    return _native.evaluate(_engine(device), a, chosen, int(count), int(seed), int(trials), progress)


def measure(xyz: Any, indices: Any, *, seed: int = 1, trials: int = 3) -> Dict[str, Any]:
    """The metrics of :func:`eval` for a subset you chose yourself.

    Args:
        xyz: (N, 3) coordinates of the whole cloud.
        indices: the kept rows of ``xyz`` (repeats count once).
        seed: the seed of the ICP motions.
        trials: ICP trials.
    """
    idx = _indices(indices)
    return _native.measure(_points(xyz), idx, int(seed), int(trials))
