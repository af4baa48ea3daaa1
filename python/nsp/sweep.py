"""Parameter sweeps from Python: ``nsp.sweep(spec, out, executor=...)``.

The spec is the one ``nsp sweep`` reads (docs/sweeps.md), as a dict or a
file path. Without an executor the whole sweep runs here (the runs of one
topology spread over the cores). With any ``concurrent.futures.Executor``
(a thread or process pool, or a ``dask.distributed`` client's
``client.get_executor()``) the runs are cut into ``shards`` shards, each
submitted as one task writing ``OUT.shards/shard_I``; the shards are then
merged into ``OUT`` exactly as ``nsp sweep merge`` does (no run missing or
twice). Either way a rerun into the same folders skips finished runs.

Returns the table as a ``pandas.DataFrame`` (or a list of dicts without
pandas), with the output folder in ``.attrs["out"]`` for a DataFrame.
"""

import csv as _csv
import json as _json
import os as _os

from . import _nsp


def _spec_json(spec):
    """The spec as JSON text; a relative model path of a spec file is taken
    beside it when it names a file there (as ``nsp sweep`` does)."""
    if isinstance(spec, dict):
        return _json.dumps(spec)
    path = _os.fspath(spec)
    with open(path) as f:
        value = _json.load(f)
    model = value.get("model") if isinstance(value, dict) else None
    if isinstance(model, str) and not _os.path.isabs(model):
        beside = _os.path.join(_os.path.dirname(_os.path.abspath(path)), model)
        if _os.path.isfile(beside):
            value["model"] = beside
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


def sweep(spec, out, executor=None, shards=None, backend="cpu"):
    """Runs a sweep into ``out`` and returns its table (see the module)."""
    text = _spec_json(spec)
    out = _os.fspath(out)
    if executor is None:
        _nsp.sweep_shard(text, out, 0, 1, backend)
        return _table(out)
    n = int(shards) if shards is not None else 4
    if n < 1:
        raise ValueError(f"shards: expected at least 1, got {n}")
    base = out + ".shards"
    dirs = [_os.path.join(base, f"shard_{i}") for i in range(n)]
    futures = [executor.submit(_run_shard, text, d, i, n, backend) for i, d in enumerate(dirs)]
    for f in futures:
        f.result()
    _nsp.sweep_merge(dirs, out)
    return _table(out)
