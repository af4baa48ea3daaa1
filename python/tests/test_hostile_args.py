"""Hostile arguments: paths that are not paths, empty output paths, node
values of the wrong shape or kind, recordings of no frame, absurd shard
counts, and error messages that name CLI flags Python does not have."""

import concurrent.futures
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import nsp

REPO = Path(__file__).resolve().parents[2]
NODE = str(REPO / "assets" / "experiments" / "node.json")


def node_spec(decays=(0.2, 0.5)):
    """A two-run sweep of the one-node model (fast)."""
    return {
        "model": NODE,
        "mode": "grid",
        "parameters": {"neuron.decay": list(decays)},
        "seeds": [1],
        "cycles": 5,
        "measures": [{"name": "m", "area": "node", "stage": "output", "stat": "mean", "from": 0}],
    }


class PathLike:
    """An os.PathLike that is neither str nor pathlib.Path."""

    def __init__(self, path):
        self.path = str(path)

    def __fspath__(self):
        return self.path


class BytesPathLike:
    def __fspath__(self):
        return b"somewhere"


@pytest.fixture
def sim():
    return nsp.Simulation(nsp.Model.builtin(), backend="cpu", seed=2)


# -- 1. paths by os.fspath semantics ----------------------------------------


@pytest.mark.parametrize("bad", [None, 3, 2.5, b"ck", BytesPathLike(), ["ck"], object()])
def test_checkpoint_refuses_a_path_that_is_not_a_path(sim, tmp_path, monkeypatch, bad):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(TypeError) as e:
        sim.checkpoint(bad)
    assert "path" in str(e.value)
    assert os.listdir(tmp_path) == []  # no directory named "None", "3", ...


def test_checkpoint_and_resume_take_any_os_pathlike(sim, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sim.step(3)
    sim.checkpoint(PathLike(tmp_path / "ck"))
    assert os.listdir(tmp_path) == ["ck"]
    again = nsp.Simulation.resume(PathLike(tmp_path / "ck"), backend="cpu")
    assert again.cycle == 3
    # The core, called directly, checks the same way.
    with pytest.raises(TypeError):
        sim._core.checkpoint(None)
    sim._core.checkpoint(PathLike(tmp_path / "ck2"))
    assert sorted(os.listdir(tmp_path)) == ["ck", "ck2"]


@pytest.mark.parametrize("bad", [None, 7, b"ck", object()])
def test_path_arguments_everywhere_refuse_non_paths(tmp_path, monkeypatch, bad):
    monkeypatch.chdir(tmp_path)
    calls = [
        lambda: nsp.Simulation.resume(bad),
        lambda: nsp._nsp.Simulation.resume(bad),
        lambda: nsp.Model.load(bad),
        lambda: nsp.load_run(bad),
        lambda: nsp.sweep(node_spec(), bad),
        lambda: nsp._nsp.sweep_shard("{}", bad),
        lambda: nsp._nsp.sweep_merge([bad], "merged"),
        lambda: nsp._nsp.sweep_merge(["a", "b"], bad),
    ]
    for call in calls:
        with pytest.raises(TypeError):
            call()
    assert os.listdir(tmp_path) == []


def test_a_spec_path_is_a_path(tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(__import__("json").dumps(node_spec()))
    table = nsp.sweep(PathLike(spec), PathLike(tmp_path / "out"))
    assert len(table) == 2
    with pytest.raises(TypeError):
        nsp.sweep(None, tmp_path / "out2")
    with pytest.raises(TypeError):
        nsp.sweep([1, 2], tmp_path / "out2")


def test_sweep_merge_refuses_one_path_for_the_list(tmp_path):
    with pytest.raises(TypeError):
        nsp._nsp.sweep_merge(str(tmp_path), str(tmp_path / "merged"))
    with pytest.raises(TypeError):
        nsp._nsp.sweep_merge(tmp_path, str(tmp_path / "merged"))


# -- 2. empty paths -------------------------------------------------------------


def test_empty_paths_are_refused(sim, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    nsp.sweep(node_spec(), "done")
    before = sorted(os.listdir(tmp_path))
    calls = [
        lambda: sim.checkpoint(""),
        lambda: sim._core.checkpoint(""),
        lambda: sim.checkpoint(PathLike("")),
        lambda: nsp.Simulation.resume(""),
        lambda: nsp.Model.load(""),
        lambda: nsp.load_run(""),
        lambda: nsp.sweep(node_spec(), ""),
        lambda: nsp.sweep(node_spec(), "", executor=concurrent.futures.ThreadPoolExecutor(1), shards=2),
        lambda: nsp._nsp.sweep_shard(__import__("json").dumps(node_spec()), ""),
        lambda: nsp._nsp.sweep_merge(["done"], ""),
        lambda: nsp._nsp.sweep_merge([""], "merged"),
    ]
    for call in calls:
        with pytest.raises(ValueError) as e:
            call()
        assert "empty path" in str(e.value)
    assert sorted(os.listdir(tmp_path)) == before  # nothing written in the current directory


def test_a_nul_in_a_path_is_refused(sim, tmp_path):
    with pytest.raises(ValueError):
        sim.checkpoint(str(tmp_path / "c\0k"))


# -- 3. node values ---------------------------------------------------------------


def test_set_output_takes_the_area_shape_or_flat(sim):
    h, w = sim.shapes["visual"]
    sim.set_output("visual", np.full((h, w), 0.5))
    assert np.all(sim.stage("visual") == np.float32(0.5))
    sim.set_output("visual", np.arange(h * w, dtype=np.int64))  # integers are values
    assert sim.stage("visual")[0, 1] == 1.0
    sim.set_output("visual", [[0.25] * w] * h)  # nested lists
    assert np.all(sim.stage("visual") == np.float32(0.25))
    sim.set_output("visual", np.full((2 * h, w), 0.75)[::2])  # a strided view
    assert np.all(sim.stage("visual") == np.float32(0.75))


def test_set_output_refuses_other_shapes_of_the_same_count(sim):
    h, w = sim.shapes["visual"]
    n = h * w
    for shape in [(2 * h, w // 2), (1, n), (n, 1), (1, h, w), (h, w, 1)]:
        with pytest.raises(nsp.ModelError) as e:
            sim.set_output("visual", np.full(shape, 0.5))
        assert f"({h}, {w}) or ({n},)" in str(e.value), shape
        assert str(shape).replace(" ", "") in str(e.value).replace(" ", "")
    for scalar in [0.5, np.float32(0.5)]:
        with pytest.raises(nsp.ModelError):
            sim.set_output("visual", scalar)
    one = nsp.Simulation(nsp.Model.load(NODE), backend="cpu")
    assert one.shapes["input"] == (1, 1)
    for scalar in [0.5, np.float32(0.5), np.array(0.5)]:  # not the (1, 1) or (1,) of one node either
        with pytest.raises(nsp.ModelError):
            one.set_output("input", scalar)
    one.set_output("input", [0.5])
    one.set_output("input", [[0.25]])
    assert one.stage("input")[0, 0] == np.float32(0.25)


def test_set_output_values_must_fit_float32(sim):
    h, w = sim.shapes["visual"]
    with pytest.raises(nsp.ModelError) as e:
        sim.set_output("visual", np.full((h, w), 1e300))
    assert "float32" in str(e.value)


def test_set_output_refuses_values_that_are_not_real_numbers(sim):
    h, w = sim.shapes["visual"]
    n = h * w
    bad = [
        None,
        np.ma.masked_array(np.full(n, 0.5), mask=[True] * n),
        np.zeros(n, dtype=[("a", "f4")]),
        np.full(n, 0.5 + 2j),
        np.ones(n, dtype=bool),
        np.array([None] * n),
        np.array(["x"] * n),
        "abc",
        [[0.5] * 3, [0.5]],
    ]
    before = sim.stage("visual").copy()
    for values in bad:
        with pytest.raises(TypeError):
            sim.set_output("visual", values)
    assert np.array_equal(sim.stage("visual"), before)  # nothing was set


def test_set_output_none_says_none(sim):
    with pytest.raises(TypeError) as e:
        sim.set_output("visual", None)
    assert "None" in str(e.value)


def test_clamp_value_is_a_real_number(sim):
    for value in ["1.0", True, None, 1 + 2j]:
        with pytest.raises(TypeError):
            sim.clamp("visual", value)
    assert sim._core is not None
    sim.clamp("visual", np.float32(0.5))
    sim.clamp("visual", 1)


# -- 4. a recording of no frame ---------------------------------------------------


def test_arm_angles_keep_their_joints_with_no_frame(sim):
    joints = sim.run(1, record="visual.output", progress=False)["arm.angles"].shape[1]
    assert joints > 0
    none = sim.run(0, record="visual.output", progress=False)
    assert none["arm.angles"].shape == (0, joints)
    assert none["visual.output"].shape == (0,) + sim.shapes["visual"]
    sparse = sim.run(3, record="visual.output", every=100, progress=False)  # cycles 1..3
    assert sparse["cycles"].shape == (0,)
    assert sparse["arm.angles"].shape == (0, joints)


# -- 5. shards --------------------------------------------------------------------


# Not an int: TypeError; an int outside 1..runs: ValueError (2**64:
# test_huge_shards_answer_at_once).
@pytest.mark.parametrize(
    "bad, error",
    [(b, TypeError) for b in [2.7, 2.0, True, "2", [2]]]
    + [(b, ValueError) for b in [0, -1, 3, 100]],
)
def test_shards_must_be_an_int_from_one_to_the_runs(tmp_path, bad, error):
    with concurrent.futures.ThreadPoolExecutor(2) as ex:
        with pytest.raises(error) as e:
            nsp.sweep(node_spec(), tmp_path / "out", executor=ex, shards=bad)
    assert "shards" in str(e.value)
    assert not (tmp_path / "out.shards").exists()


def test_huge_shards_answer_at_once(tmp_path):
    """2**64 shards used to build 2**64 folder names: hang, then memory."""
    code = (
        "import concurrent.futures as cf, json, sys, nsp\n"
        "spec = json.loads(sys.argv[1])\n"
        "with cf.ThreadPoolExecutor(1) as ex:\n"
        "    try:\n"
        "        nsp.sweep(spec, sys.argv[2], executor=ex, shards=2**64)\n"
        "    except ValueError as e:\n"
        "        print('refused:', e)\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, __import__("json").dumps(node_spec()), str(tmp_path / "big")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert p.returncode == 0, p.stderr
    assert "refused:" in p.stdout and "shards" in p.stdout


def test_shards_as_numpy_int_and_the_default_for_a_small_sweep(tmp_path):
    with concurrent.futures.ThreadPoolExecutor(2) as ex:
        a = nsp.sweep(node_spec(), tmp_path / "a", executor=ex, shards=np.int64(2))
        b = nsp.sweep(node_spec(), tmp_path / "b", executor=ex)  # default 4, 2 runs: 2 shards
    assert len(a) == len(b) == 2
    assert sorted(os.listdir(tmp_path / "b.shards")) == ["shard_0", "shard_1"]


def test_shards_go_beside_an_out_with_a_trailing_slash(tmp_path):
    with concurrent.futures.ThreadPoolExecutor(2) as ex:
        table = nsp.sweep(node_spec(), str(tmp_path / "res") + os.sep, executor=ex, shards=2)
    assert len(table) == 2
    assert (tmp_path / "res.shards" / "shard_1").is_dir()


def test_an_executor_must_submit(tmp_path):
    with pytest.raises(TypeError) as e:
        nsp.sweep(node_spec(), tmp_path / "out", executor=object(), shards=2)
    assert "executor" in str(e.value)


# -- 6. messages for Python callers ------------------------------------------------


def test_a_folder_holding_another_sweep_says_what_python_can_do(tmp_path):
    nsp.sweep(node_spec(), tmp_path / "out")
    with pytest.raises(nsp.ModelError) as e:
        nsp.sweep(node_spec(decays=(0.3, 0.6)), tmp_path / "out")
    msg = str(e.value)
    assert "holds another sweep" in msg
    assert "--force" not in msg and "--out" not in msg
    assert "choose another output directory" in msg


def test_a_folder_of_other_files_says_what_python_can_do(tmp_path):
    nsp.sweep(node_spec(), tmp_path / "done")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    for call in [
        lambda: nsp.sweep(node_spec(), tmp_path / "out"),
        lambda: nsp._nsp.sweep_merge([str(tmp_path / "done")], str(tmp_path / "out")),
    ]:
        with pytest.raises(nsp.NspError) as e:
            call()
        msg = str(e.value)
        assert "not empty" in msg and "choose another output directory" in msg, msg
        assert "--force" not in msg and "--out" not in msg, msg
    assert (tmp_path / "out" / "notes.txt").read_text() == "mine"


def test_the_cli_message_is_unchanged(tmp_path):
    """The rewording is the binding's: `nsp sweep` still offers --force."""
    bin_ = os.environ.get("NSP_BIN", str(REPO / "target" / "release" / "nsp"))
    if not os.path.exists(bin_):
        pytest.skip("no nsp binary")
    import json

    nsp.sweep(node_spec(), tmp_path / "out")
    spec = tmp_path / "other.json"
    spec.write_text(json.dumps(node_spec(decays=(0.3, 0.6))))
    p = subprocess.run([bin_, "sweep", str(spec), "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert p.returncode != 0 and "--force" in p.stderr
