"""nsp.sweep: one process, a thread pool and a Dask LocalCluster give the
same table row for row, equal to the CLI's merged shards; bad specs raise
ModelError with the JSON path."""

import concurrent.futures
import os
import shutil
import subprocess

import pytest

import nsp

SPEC = {
    "model": None,
    "mode": "grid",
    "parameters": {
        "areas.visual.calibration.excitatory": [1.5, 2.5, 3.5],
        "areas.visual.calibration.inhibitory": {"from": 4, "to": 8, "steps": 2},
    },
    "seeds": [1, 2],
    "cycles": 80,
    "measures": [
        {"name": "visual_mean", "area": "visual", "stage": "output", "stat": "mean", "from": 20},
        {"name": "motor_std", "area": "motor", "stage": "output", "stat": "std", "from": 0},
    ],
    "record": None,
}


def rows(df):
    """The table without its timing column, as plain lists."""
    return df.drop(columns=["seconds"]).values.tolist()


def test_one_process_and_thread_pool_agree(tmp_path):
    one = nsp.sweep(SPEC, tmp_path / "one")
    assert list(one.columns) == [
        "areas.visual.calibration.excitatory",
        "areas.visual.calibration.inhibitory",
        "seed",
        "visual_mean",
        "motor_std",
        "status",
        "seconds",
    ]
    assert len(one) == 12 and (one["status"] == "ok").all()
    assert one["visual_mean"].nunique() > 1
    with concurrent.futures.ThreadPoolExecutor(2) as ex:
        pooled = nsp.sweep(SPEC, tmp_path / "pool", executor=ex, shards=3)
    assert rows(pooled) == rows(one)
    # The comparison catches a wrong table.
    wrong = pooled.copy()
    wrong.loc[3, "visual_mean"] += 1e-9
    assert rows(wrong) != rows(one)
    # Parquet holds the same rows.
    pa = pytest.importorskip("pyarrow.parquet")
    t = pa.read_table(tmp_path / "one" / "results.parquet").to_pandas()
    assert rows(t) == rows(one)


def test_dask_local_cluster_agrees_with_cli_shards(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    one = nsp.sweep(SPEC, tmp_path / "one")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            dask = nsp.sweep(SPEC, tmp_path / "dask", executor=client.get_executor(), shards=4)
    assert rows(dask) == rows(one)
    # The CLI's shards merged give the same table.
    exe = shutil.which("nsp") or os.environ.get("NSP_BIN")
    if exe is None:
        pytest.skip("no nsp binary on PATH (set NSP_BIN)")
    spec = tmp_path / "spec.json"
    import json

    spec.write_text(json.dumps(SPEC))
    dirs = []
    for i in range(3):
        d = tmp_path / f"cli_{i}"
        subprocess.run([exe, "sweep", str(spec), "--out", str(d), "--backend", "cpu", "--shard", f"{i}/3", "-q"], check=True, timeout=300)
        dirs.append(str(d))
    subprocess.run([exe, "sweep", "merge", *dirs, "--out", str(tmp_path / "cli")], check=True, timeout=60)
    import pandas as pd

    cli = pd.read_csv(tmp_path / "cli" / "results.csv", keep_default_na=False, na_values=["NaN"])
    assert rows(cli) == rows(one)


def test_bad_spec_raises_model_error_with_path(tmp_path):
    bad = dict(SPEC, parameters={"areas.nowhere.size": [3]})
    with pytest.raises(nsp.ModelError) as e:
        nsp.sweep(bad, tmp_path / "bad")
    assert "parameters.areas.nowhere.size" in str(e.value)


def test_ctrl_c_stops_a_sweep_which_then_resumes(tmp_path, interrupt_after):
    spec = dict(SPEC, seeds=list(range(1, 41)), cycles=2000)
    took = interrupt_after(0.5, lambda: nsp.sweep(spec, tmp_path / "s"))
    # The 240 runs take about 10 s on two cores; the interrupt ends the
    # current runs only.
    assert took < 20, took
    done = len(list((tmp_path / "s" / "runs").glob("*/manifest.json")))
    assert done < 240
    table = nsp.sweep(spec, tmp_path / "s")
    assert len(table) == 240 and (table["status"] == "ok").all()


def test_ctrl_c_stops_the_shards_a_thread_pool_runs(tmp_path, interrupt_after):
    spec = dict(SPEC, seeds=list(range(1, 81)), cycles=2000)

    def pooled():
        # Leaving the pool waits for its threads: they stop their shards.
        with concurrent.futures.ThreadPoolExecutor(2) as ex:
            nsp.sweep(spec, tmp_path / "s", executor=ex, shards=2)

    took = interrupt_after(0.5, pooled)
    # The 480 runs take about 20 s on two cores.
    assert took < 8, took
    shards = sorted((tmp_path / "s.shards").glob("shard_*"))
    done = sum(len(list(d.glob("runs/*/manifest.json"))) for d in shards)
    assert len(shards) == 2 and done < 480
