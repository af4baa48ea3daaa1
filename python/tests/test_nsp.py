"""The Python package as a user drives it: models, runs, arrays, clamps,
checkpoints, pictures, and the same numbers as `nsp run`."""

import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import nsp

REPO = Path(__file__).resolve().parents[2]
NSP_BIN = os.environ.get("NSP_BIN", str(REPO / "target" / "release" / "nsp"))


def cli(*args, cwd=None):
    """Runs the nsp binary; skips when it has not been built."""
    if not os.path.exists(NSP_BIN):
        pytest.skip(f"no nsp binary at {NSP_BIN} (cargo build --release, or set NSP_BIN)")
    p = subprocess.run([NSP_BIN, *args], cwd=cwd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return p


# -- models ---------------------------------------------------------------


def test_model_get_set_and_validation():
    m = nsp.Model.builtin()
    assert m.name == "neurobot2" and "visual" in m.areas and "vc2vc.exc" in m.classes
    m.set("areas.visual.calibration.excitatory", 2.5)
    assert m.get("areas.visual.calibration.excitatory") == 2.5
    assert m.get("areas[1].calibration.excitatory") == 2.5
    before = m.to_json()
    with pytest.raises(nsp.ModelError) as e:
        m.set("areas.visual.neuron.decay", 1.5)
    assert e.value.path == "areas[1].neuron.decay" and "[0, 1]" in str(e.value)
    assert m.to_json() == before, "a refused change leaves the model as it was"
    with pytest.raises(nsp.ModelError) as e:
        m.set("areas.visul.neuron.decay", 0.5)
    assert "visul" in str(e.value) and "visual" in str(e.value)
    with pytest.raises(nsp.ModelError):
        m.set("areas.visual.no_such_key", 1)
    with pytest.raises(TypeError):
        m.set("areas.visual.calibration.excitatory", object())
    # A JSON round trip gives the same model.
    assert nsp.Model.from_json(m.to_json()).to_json() == m.to_json()


def test_model_files_and_bad_files(tmp_path):
    with pytest.raises(nsp.ModelError):
        nsp.Model.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text('{"areas": 3}')
    with pytest.raises(nsp.ModelError) as e:
        nsp.Model.load(tmp_path / "bad.json")
    assert e.value.path
    with pytest.raises(nsp.ModelError):
        nsp.Model.from_json("not json")


# -- runs -------------------------------------------------------------------


def test_run_returns_arrays_of_the_documented_shapes():
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    rec = sim.run(30, record=["visual.output", "motor.activation"], every=3, progress=False)
    assert sim.cycle == 30
    assert rec["cycles"].dtype == np.int64 and list(rec["cycles"]) == list(range(0, 30, 3))
    h, w = sim.shapes["visual"]
    assert rec["visual.output"].shape == (10, h, w) and rec["visual.output"].dtype == np.float32
    assert rec["motor.activation"].shape[0] == 10
    assert rec["arm.angles"].shape == (10, 3)
    assert sim.stage("visual", "activation").shape == (h, w)
    # The last recorded frame is the state after cycle 27, not the state now.
    assert not np.array_equal(rec["visual.output"][-1], sim.stage("visual"))


def test_a_run_equals_nsp_run_bit_for_bit(tmp_path):
    out = tmp_path / "run"
    cli("run", "--cycles", "80", "--seed", "7", "--backend", "cpu", "--record", "visual,motor.output",
        "--record-every", "2", "--no-frames", "-q", "--out", str(out))
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu", seed=7)
    rec = sim.run(80, record=["visual", "motor.output"], every=2, progress=False)
    names = sorted(p.stem for p in (out / "record").glob("*.npy"))
    assert "visual.activation" in names and "motor.output" in names
    for name in names:
        disk = np.load(out / "record" / f"{name}.npy")
        assert disk.dtype == rec[name].dtype, name
        assert np.array_equal(disk, rec[name]), name
    sp = pytest.importorskip("scipy.sparse")
    for f in (out / "links" / "final").glob("*.npz"):
        w = sim.weights(f.stem)
        disk = sp.load_npz(f)
        assert np.array_equal(disk.data, w.data) and np.array_equal(disk.indices, w.indices), f.stem
    # A different seed gives a different run: the comparison can fail.
    other = nsp.Simulation(nsp.Model.builtin(), backend="cpu", seed=8).run(80, record="visual", every=2, progress=False)
    assert not np.array_equal(other["visual.activation"], rec["visual.activation"])


def test_changing_a_parameter_between_runs_changes_the_result():
    m = nsp.Model.builtin()
    a = nsp.Simulation(m, backend="cpu").run(40, record="visual.output", progress=False)["visual.output"]
    m.set("areas.visual.calibration.excitatory", 0.5)
    b = nsp.Simulation(m, backend="cpu").run(40, record="visual.output", progress=False)["visual.output"]
    assert not np.array_equal(a, b)


def test_clamps_hold_outputs_and_release():
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    sim.step(5)
    sim.clamp("visual", 0.75, rect=(1, 2, 3, 4))
    sim.clamp("visual", 0.25, nodes=[(0, 0)])
    rec = sim.run(10, record="visual.output", progress=False)["visual.output"]
    assert np.all(rec[:, 2:5, 1:4] == np.float32(0.75))
    assert np.all(rec[:, 0, 0] == np.float32(0.25))
    assert not np.all(rec[:, 6:, 6:] == np.float32(0.75)), "only the clamped nodes"
    sim.release()
    sim.step(3)
    assert not np.all(sim.stage("visual")[2:5, 1:4] == np.float32(0.75))
    with pytest.raises(nsp.ModelError):
        sim.clamp("visual", 1.0, rect=(0, 0, 99, 99))
    with pytest.raises(nsp.ModelError):
        sim.clamp("visual", float("nan"))


def test_set_output_and_weights():
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    h, w = sim.shapes["retina"]
    sim.set_output("retina", np.full((h, w), 0.5))
    assert np.all(sim.stage("retina") == np.float32(0.5))
    with pytest.raises(nsp.ModelError):
        sim.set_output("retina", np.zeros(3))
    pytest.importorskip("scipy")
    wts = sim.weights("vc2vc", "exc")
    vh, vw = sim.shapes["visual"]
    assert wts.shape == (vh * vw, vh * vw) and wts.nnz > 0


def test_checkpoint_and_resume_continue_bit_for_bit(tmp_path):
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu", seed=3)
    sim.run(25, progress=False)
    sim.checkpoint(tmp_path / "ck")
    with pytest.raises(nsp.CheckpointError):
        sim.checkpoint(tmp_path / "ck")  # never replaces a directory
    a = sim.run(30, record="visual", progress=False)
    again = nsp.Simulation.resume(tmp_path / "ck", backend="cpu")
    assert again.cycle == 25
    b = again.run(30, record="visual", progress=False)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    with pytest.raises(nsp.CheckpointError):
        nsp.Simulation.resume(tmp_path / "nope")


def test_pictures():
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    sim.step(3)
    img = sim.frame()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.std() > 0
    assert sim._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"


def test_load_run(tmp_path):
    out = tmp_path / "run"
    cli("run", "--cycles", "10", "--backend", "cpu", "--record", "visual.output", "--no-frames", "-q", "--out", str(out))
    run = nsp.load_run(out)
    assert run["manifest"]["status"] == "completed"
    assert run["record"]["visual.output"].shape[0] == 10
    assert run["model"].name == "neurobot2"


# -- hostile calls ------------------------------------------------------------


@pytest.mark.parametrize(
    "call",
    [
        lambda s: s.run("10"),
        lambda s: s.run(-1),
        lambda s: s.run(2**70),
        lambda s: s.run(5, record=5),
        lambda s: s.run(5, record="visul"),
        lambda s: s.run(5, record="visual.bogus"),
        lambda s: s.run(5, record="visual", every=0),
        lambda s: s.run(5, output="pandas"),
        lambda s: s.run(10**12, record="all"),
        lambda s: s.stage("nowhere"),
        lambda s: s.stage("visual", "bogus"),
        lambda s: s.weights("nope.exc"),
        lambda s: s.release("nowhere"),
        lambda s: s.clamp("visual", 1.0, nodes=[(-1, 0)]),
        lambda s: s.clamp("visual", 1.0, nodes=[(0, 0)], rect=(0, 0, 1, 1)),
    ],
)
def test_hostile_calls_raise_model_errors(call):
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    with pytest.raises(nsp.ModelError):
        call(sim)
    sim.step(1)  # still usable
    assert sim.cycle == 1


def test_bad_constructor_arguments():
    with pytest.raises(nsp.ModelError):
        nsp.Simulation("neurobot2")
    with pytest.raises(nsp.ModelError):
        nsp.Simulation(nsp.Model.builtin(), backend="tpu")
    with pytest.raises(nsp.ModelError):
        nsp.Simulation(nsp.Model.builtin(), seed=-3)


# -- threads and interrupts -----------------------------------------------------


def test_a_run_releases_the_gil():
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    count = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        time.sleep(0.2)
        idle_start = count[0]
        time.sleep(0.5)
        idle_rate = (count[0] - idle_start) / 0.5
        start, t0 = count[0], time.perf_counter()
        sim.step(3000)
        busy_rate = (count[0] - start) / (time.perf_counter() - t0)
    finally:
        stop.set()
        t.join()
    # Holding the GIL through the run would leave the spinning thread a few
    # switch intervals at chunk boundaries only.
    assert busy_rate > 0.2 * idle_rate, (busy_rate, idle_rate)


def test_ctrl_c_stops_a_run_cleanly(interrupt_after):
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    interrupt_after(0.5, lambda: sim.run(1_000_000, record="visual.output", every=10, progress=False))
    rec = sim.last_recording
    frames = len(rec["cycles"])
    assert 0 < frames == rec["visual.output"].shape[0] == rec["arm.angles"].shape[0]
    assert sim.cycle - 10 <= rec["cycles"][-1] <= sim.cycle - 1
    before = sim.cycle
    assert before < 1_000_000
    sim.step(2)  # the simulation goes on from where it stopped
    assert sim.cycle == before + 2


def test_ctrl_c_stops_a_step(interrupt_after):
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    # A billion cycles would take hours; the interrupt ends it within a chunk.
    took = interrupt_after(0.5, lambda: sim.step(10**9))
    assert took < 5, took
    before = sim.cycle
    assert 0 < before < 10**9
    sim.step(2)
    assert sim.cycle == before + 2


def test_a_simulation_moves_between_threads():
    model = nsp.Model.builtin()
    here = nsp.Simulation(model, backend="cpu", seed=3)
    there = nsp.Simulation(model, backend="cpu", seed=3)
    here.step(40)
    # Made in this thread, run in another (an unsendable class raised
    # pyo3's PanicException here).
    errors = []

    def work():
        try:
            there.step(40)
        except BaseException as e:  # reported below, not lost in the thread
            errors.append(e)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert errors == []
    assert there.cycle == here.cycle == 40
    assert (there.stage("visual", "output") == here.stage("visual", "output")).all()
    # The comparison catches another state.
    here.step(1)
    assert not (there.stage("visual", "output") == here.stage("visual", "output")).all()


def test_one_simulation_from_two_threads_at_once():
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu", seed=4)
    ref = nsp.Simulation(nsp.Model.builtin(), backend="cpu", seed=4)
    ref.step(20000)
    errors = []

    def work():
        try:
            sim.step(20000)
        except BaseException as e:
            errors.append(e)

    t = threading.Thread(target=work)
    t.start()
    # While the other thread runs, a call either waits its turn between two
    # chunks or is refused with RuntimeError ("already borrowed"): never a
    # panic, never a torn state.
    while t.is_alive():
        try:
            sim.cycle
            sim.stage("motor", "output")
        except RuntimeError:
            pass
        time.sleep(0.001)
    t.join()
    assert errors == []
    assert sim.cycle == 20000
    assert (sim.stage("visual", "output") == ref.stage("visual", "output")).all()


def test_xarray_output_and_a_progress_bar():
    pytest.importorskip("xarray")
    sim = nsp.Simulation(nsp.Model.builtin(), backend="cpu")
    ds = sim.run(20, record="visual.output", every=2, output="xarray", progress=True)
    assert list(ds["cycle"].values) == list(range(0, 20, 2))
    assert ds["visual.output"].shape == (10, *sim.shapes["visual"])
    assert np.array_equal(ds["visual.output"].values, sim.last_recording["visual.output"])
