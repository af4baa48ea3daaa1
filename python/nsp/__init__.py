"""nsp: the Neurobotics Simulation Package (Saxon 1991) from Python.

Build or load a model, run it, look at NumPy arrays, change a parameter,
run again::

    import nsp
    model = nsp.Model.builtin()                      # Neurobot II
    model.set("areas.visual.calibration.excitatory", 2.5)
    sim = nsp.Simulation(model, backend="cpu", seed=1)
    rec = sim.run(500, record=["visual.output", "motor"], every=5)
    rec["visual.output"].shape                       # (100, 32, 32), float32
    rec["arm.angles"]                                # (100, 3)
    w = sim.weights("vc2vc.exc")                     # scipy.sparse.csr_array
    sim.clamp("retina", 1.0, rect=(0, 0, 3, 3))      # hold outputs
    sim.frame()                                      # RGB image (H, W, 3)

Results are bit for bit those of ``nsp run`` on the same model, seed and CPU
backend. Long runs release the GIL, show a progress bar when tqdm is
installed, and stop cleanly on Ctrl-C (``KeyboardInterrupt``; what was
recorded so far is in ``sim.last_recording``).
"""

import time as _time

from . import _nsp
from ._args import fspath as _fspath, node_values as _node_values
from .errors import CheckpointError, InternalError, ModelError, NspError, SimulationError

from .sweep import sweep

__version__ = _nsp.__version__
STAGES = tuple(_nsp.STAGES)
Model = _nsp.Model

__all__ = [
    "Model",
    "Simulation",
    "sweep",
    "load_run",
    "to_xarray",
    "NspError",
    "ModelError",
    "SimulationError",
    "CheckpointError",
    "InternalError",
    "STAGES",
]

# Seconds of simulation between two returns to Python (progress, Ctrl-C).
_CHUNK_SECONDS = 0.1


def _record_spec(record):
    if record is None:
        return ""
    if isinstance(record, str):
        return record
    try:
        items = list(record)
    except TypeError:
        raise ModelError(f"record must be a string or a list of strings (got {type(record).__name__})", "record")
    for item in items:
        if not isinstance(item, str):
            raise ModelError(f"record items must be strings like 'visual.output' (got {item!r})", "record")
        if "," in item:
            raise ModelError(f"record item {item!r} holds a comma; give a list", "record")
    return ",".join(items)


def _count(name, value, minimum=0):
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            import numpy as np

            if isinstance(value, np.integer):
                value = int(value)
            else:
                raise TypeError
        except (TypeError, ImportError):
            raise ModelError(f"{name} must be an integer (got {value!r})", name) from None
    if value < minimum:
        raise ModelError(f"{name} must be at least {minimum} (got {value})", name)
    if value >= 2**63:
        raise ModelError(f"{name} is too large (got {value})", name)
    return value


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress_bar(total, progress):
    """A tqdm bar (the notebook one in Jupyter) when asked or, by default,
    for runs long enough to want one; otherwise nothing."""
    if progress is False:
        return _NoBar()
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, unit="cycle", leave=False, disable=None if progress is None else not progress)


class Simulation:
    """A model grown into a network on an engine, coupled to its world.

    ``Simulation(model, backend="auto" | "cpu" | "gpu", seed=None)``: the
    seed defaults to the model's. ``cycle`` is the next cycle to run.
    """

    def __init__(self, model, backend="auto", seed=None, *, _core=None):
        if _core is not None:
            self._core = _core
        else:
            if not isinstance(model, Model):
                raise ModelError(f"model must be an nsp.Model (got {type(model).__name__})", "model")
            if not isinstance(backend, str):
                raise ModelError(f"backend must be 'auto', 'cpu' or 'gpu' (got {backend!r})", "backend")
            if seed is not None:
                seed = _count("seed", seed)
            self._core = _nsp.Simulation(model, backend, seed)
        self.last_recording = None

    @classmethod
    def resume(cls, path, backend="auto"):
        """Continue from a checkpoint directory (``nsp run
        --checkpoint-every`` or :meth:`checkpoint`), bit for bit. ``path``
        is a ``str`` or ``os.PathLike``."""
        return cls(None, _core=_nsp.Simulation.resume(_fspath("path", path), backend))

    # -- state -------------------------------------------------------------
    @property
    def cycle(self):
        return self._core.cycle

    @property
    def model(self):
        """A copy of the model this simulation runs."""
        return self._core.model

    @property
    def engine(self):
        return self._core.engine

    @property
    def engine_note(self):
        return self._core.engine_note

    @property
    def shapes(self):
        """``{area: (height, width)}``."""
        return dict(self._core.shapes)

    def stage(self, area, stage="output"):
        """One stage of an area now, float32 ``[height, width]``."""
        return self._core.stage(area, stage)

    def weights(self, link_class, cls=None):
        """A link class' weights as ``scipy.sparse.csr_array`` (sink rows,
        source columns). ``weights("vc2vc.exc")`` or ``weights("vc2vc",
        "exc")``. Mirrored borders can hold two entries for one pair: do
        not ``sum_duplicates()`` before comparing link by link."""
        name = link_class if cls is None else f"{link_class}.{cls}"
        data, indices, indptr, shape = self._core.weights_csr(name)
        try:
            import scipy.sparse as sp
        except ImportError:
            raise ImportError("Simulation.weights needs scipy (pip install scipy)") from None
        make = getattr(sp, "csr_array", sp.csr_matrix)
        return make((data, indices, indptr), shape=shape)

    # -- changing it ----------------------------------------------------------
    def set_output(self, area, values):
        """Sets an area's output now. ``values`` has the area's shape
        ``(height, width)`` or is flat, ``(height * width,)`` in C order;
        any other shape raises ``nsp.ModelError``. Its dtype must be an
        integer or floating-point one (stored as float32, every value
        finite); ``None``, booleans, complex numbers, structured or object
        arrays and masked arrays raise ``TypeError``. A neural area's next
        update replaces it; use :meth:`clamp` to hold it."""
        self._core.set_output(area, _node_values(values))

    def clamp(self, area, value, nodes=None, rect=None):
        """Holds outputs at ``value`` from now on: the whole area,
        ``nodes=[(x, y), ...]`` or ``rect=(x0, y0, x1, y1)`` (inclusive).
        The next cycle's links, the arm and the recorded ``output`` stage
        see the clamped value. ``value`` is a real number (not a string or
        a bool)."""
        import numbers

        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise TypeError(f"value must be a real number (got {type(value).__name__})")
        self._core.clamp(area, float(value), nodes, rect)

    def release(self, area=None):
        """Releases the clamps of ``area``, or all of them."""
        self._core.release(area)

    def checkpoint(self, path):
        """Writes a checkpoint directory at ``path`` (a ``str`` or
        ``os.PathLike``, not empty; it must not exist)."""
        self._core.checkpoint(_fspath("path", path))

    # -- running ---------------------------------------------------------------
    def run(self, cycles, record=None, every=1, progress=None, output="dict", max_bytes=4 << 30):
        """Runs ``cycles`` cycles and returns what was recorded.

        ``record``: ``"all"``, an area (every stage), ``"AREA.STAGE"``, or a
        list of those; recorded after every ``every``-th cycle counted from
        cycle 0 (as ``nsp run --record-every``). Returns a dict of NumPy
        arrays: ``"AREA.STAGE"`` float32 ``[frames, height, width]``,
        ``"cycles"`` int64 ``[frames]`` and, with an arm, ``"arm.angles"``
        float32 ``[frames, joints]`` (``[0, joints]`` when no frame falls
        in the run); ``output="xarray"`` gives an
        ``xarray.Dataset`` instead. ``progress``: ``None`` shows a tqdm bar
        in terminals and notebooks when tqdm is installed, ``False`` never.
        A recording larger than ``max_bytes`` is refused before running.
        """
        cycles = _count("cycles", cycles)
        every = _count("every", every, 1)
        if output not in ("dict", "xarray"):
            raise ModelError(f"output must be 'dict' or 'xarray' (got {output!r})", "output")
        spec = _record_spec(record)
        if spec:
            self._core.start_recording(spec, every, cycles, _count("max_bytes", max_bytes))
        bar = _progress_bar(cycles, progress)
        try:
            self._advance(cycles, bar.update)
        finally:
            bar.close()
            self.last_recording = self._core.take_recording() if spec else {}
        if output == "xarray":
            return to_xarray(self.last_recording)
        return self.last_recording

    def step(self, n=1):
        """Runs ``n`` cycles (no recording); Ctrl-C stops it between two
        cycles, as it does :meth:`run`."""
        self._advance(_count("n", n), lambda done: None)

    def _advance(self, cycles, on_chunk):
        """Runs ``cycles`` cycles in chunks of about 0.1 s, so that Ctrl-C
        (checked between chunks) and a progress bar stay live; calls
        ``on_chunk(n)`` after each chunk of ``n`` cycles."""
        done, chunk = 0, 1
        while done < cycles:
            n = min(chunk, cycles - done)
            t0 = _time.perf_counter()
            self._core.advance(n)
            elapsed = _time.perf_counter() - t0
            done += n
            on_chunk(n)
            if elapsed < _CHUNK_SECONDS / 2:
                chunk = min(chunk * 2, 1 << 20)
            elif elapsed > _CHUNK_SECONDS * 2 and chunk > 1:
                chunk //= 2

    # -- pictures --------------------------------------------------------------
    def frame(self):
        """The environment frame now (world, retina, every area) as an RGB
        array ``uint8 [height, width, 3]``."""
        return self._core.frame()

    def _repr_png_(self):
        return self._core.frame_png()

    def __repr__(self):
        return f"nsp.Simulation({self.model.name!r}, engine={self.engine!r}, cycle={self.cycle})"


def to_xarray(recording):
    """A recording dict as an ``xarray.Dataset`` with a ``cycle``
    coordinate (needs xarray)."""
    import xarray as xr

    cycles = recording.get("cycles")
    data = {}
    for key, arr in recording.items():
        if key == "cycles":
            continue
        if key == "arm.angles":
            data[key] = (("cycle", "joint"), arr)
        else:
            area = key.split(".")[0]
            data[key] = (("cycle", f"{area}_y", f"{area}_x"), arr)
    return xr.Dataset(data, coords={"cycle": cycles})


def load_run(path):
    """A finished run directory (``nsp run --out DIR``) as a dict: its
    ``manifest`` (parsed JSON), ``record`` (``AREA.STAGE`` -> array, as
    written), and ``weights(link_class, which="final")`` to load
    ``links/{initial,final}/LINK.CLASS.npz`` with SciPy."""
    import json
    import os

    import numpy as np

    path = _fspath("path", path)
    with open(os.path.join(path, "manifest.json"), encoding="utf-8") as f:
        manifest = json.load(f)
    record = {}
    rdir = os.path.join(path, "record")
    if os.path.isdir(rdir):
        for name in sorted(os.listdir(rdir)):
            if name.endswith(".npy") and not name.startswith("."):
                record[name[: -len(".npy")]] = np.load(os.path.join(rdir, name))

    def weights(link_class, which="final"):
        import scipy.sparse as sp

        return sp.load_npz(os.path.join(path, "links", which, f"{link_class}.npz"))

    return {"manifest": manifest, "record": record, "weights": weights, "model": Model.load(os.path.join(path, "manifest.json"))}
