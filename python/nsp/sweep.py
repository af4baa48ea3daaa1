"""Parameter sweeps from Python: ``nsp.sweep(spec, out, executor=...)``.

The spec is the one ``nsp sweep`` reads (docs/sweeps.md), as a dict or a
file path. Without an executor the whole sweep runs here (the runs of one
topology spread over the cores). With any ``concurrent.futures.Executor``
(a thread or process pool, or a ``dask.distributed`` client's
``client.get_executor()``) the runs are cut into ``shards`` shards, each
submitted as one task writing ``OUT.shards/shard_I``; the shards are then
merged into ``OUT`` exactly as ``nsp sweep merge`` does (no run missing or
twice). Either way a rerun into the same folders skips finished runs.

``out`` must be a new or empty directory, or hold an earlier run of the
same sweep (which is resumed); a folder holding another sweep is refused
(``nsp.ModelError``): choose another ``out`` or remove it (there is no
``force``). Paths (``spec`` as a file, ``out``) are ``str`` or
``os.PathLike`` and not empty. ``shards`` is an ``int`` from 1 to the
number of runs of the sweep (default: 4, or fewer for a smaller sweep); it
is used only with an executor.

Returns the table as a ``pandas.DataFrame`` (or a list of dicts without
pandas), with the output folder in ``.attrs["out"]`` for a DataFrame.
"""

import csv as _csv
import json as _json
import operator as _operator
import os as _os

from . import _nsp
from ._args import fspath as _fspath
from .errors import ModelError


def _spec_json(spec):
    """The spec as JSON text, its relative model path made absolute (as
    ``nsp sweep`` does): beside a spec file when it names a file there,
    else from the working directory, so that shards and merges may run
    anywhere."""
    if isinstance(spec, dict):
        value, base = dict(spec), None
    elif isinstance(spec, (list, tuple)) or spec is None:
        raise TypeError(f"spec must be a dict or the path of a spec file (got {type(spec).__name__})")
    else:
        path = _fspath("spec", spec)
        with open(path) as f:
            value = _json.load(f)
        base = _os.path.dirname(_os.path.abspath(path))
    model = value.get("model") if isinstance(value, dict) else None
    if isinstance(model, str) and model and not _os.path.isabs(model):
        beside = _os.path.join(base, model) if base is not None else None
        value["model"] = beside if beside and _os.path.isfile(beside) else _os.path.abspath(model)
    return _json.dumps(value)


def _run_shard(spec_json, out, index, count, backend):
    """One shard (a module-level function, so process pools can pickle it)."""
    return _nsp.sweep_shard(spec_json, out, index, count, backend)


def _table(out):
    path = _os.path.join(out, "results.csv")
    try:
        import pandas as pd
    except ImportError:
        with open(path, newline="") as f:
            return list(_csv.DictReader(f))
    df = pd.read_csv(path, keep_default_na=False, na_values=["NaN"])
    df.attrs["out"] = out
    return df


def _shards(shards, text):
    """The shard count: an int (not a bool) from 1 to the sweep's runs."""
    if shards is not None:
        try:
            if isinstance(shards, bool):
                raise TypeError
            shards = _operator.index(shards)  # an int or numpy integer; not 2.7, "2" or np.bool_
        except TypeError:
            raise TypeError(f"shards must be an int (got {type(shards).__name__} {shards!r})") from None
        if shards < 1:
            raise ModelError(f"shards must be at least 1 (got {shards})", "shards")
    runs = _nsp.sweep_runs(text)
    if shards is None:
        return max(1, min(4, runs))
    if shards > max(runs, 1):
        raise ModelError(
            f"shards must be at most the sweep's number of runs, {runs} (got {shards}); "
            "a shard holds at least one run",
            "shards",
        )
    return shards


def sweep(spec, out, executor=None, shards=None, backend="cpu"):
    """Runs a sweep into ``out`` and returns its table (see the module)."""
    text = _spec_json(spec)
    out = _fspath("out", out)
    if executor is None:
        # ``shards`` is only for an executor (checked there).
        _nsp.sweep_shard(text, out, 0, 1, backend)
        return _table(out)
    n = _shards(shards, text)
    if not callable(getattr(executor, "submit", None)):
        raise TypeError(
            f"executor must be a concurrent.futures.Executor (with submit), got {type(executor).__name__}"
        )
    # Beside OUT, also for "res/" (not the hidden "res/.shards" inside it).
    base = _os.path.normpath(out) + ".shards"
    dirs = [_os.path.join(base, f"shard_{i}") for i in range(n)]
    futures = [executor.submit(_run_shard, text, d, i, n, backend) for i, d in enumerate(dirs)]
    try:
        for f in futures:
            f.result()
    except BaseException:
        # Ctrl-C (or a failed shard): the shards not yet started never
        # start, those running on this process' threads stop (Ctrl-C
        # reaches only the main thread), and the same call resumes the rest.
        for f in futures:
            f.cancel()
        _nsp.stop_sweeps()
        raise
    _nsp.sweep_merge(dirs, out)
    return _table(out)
