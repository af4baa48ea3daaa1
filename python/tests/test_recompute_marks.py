"""The experiments' measurement data as a judge would use it: run an
experiment, recompute its marks from data/seed_S/*.npy with
examples/recompute_marks.py (NumPy alone, not nsp's code), and check that
the recomputation catches data that does not match the report."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
NSP_BIN = os.environ.get("NSP_BIN", str(REPO / "target" / "release" / "nsp"))
SCRIPT = REPO / "examples" / "recompute_marks.py"

# experiment -> (seeds, marks the recomputation must cover)
EXPERIMENTS = {
    "self_org": (2, ["nn_accuracy", "shuffled_accuracy", "feedforward_removed_accuracy", "peak_over_half"]),
    "bubbles": (1, ["spacing", "psi6", "stationary_drift_per_100", "probabilistic_cv", "onset_measured", "kohonen_contrast", "spacing_torus_relative_error"]),
    "tracing": (2, ["feedback_share", "decay_share", "feedback_share_with_decay"]),
    "neurobot2": (2, ["oscillator_off_unexplained", "readout_r2", "readout_r2_shuffled", "weights_above_095_at_20k"]),
    "neurobot2 --calibration homeostatic": (1, ["per_calibration_1_visual_mean_output", "per_calibration_1_motor_mean_output", "calibrations_working", "control_calibrations_working"]),
}


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    if not os.path.exists(NSP_BIN):
        pytest.skip(f"no nsp binary at {NSP_BIN} (cargo build --release, or set NSP_BIN)")
    base = tmp_path_factory.mktemp("experiments")
    out = {}
    for name, (seeds, _) in EXPERIMENTS.items():
        d = base / name.replace(" ", "_")
        p = subprocess.run(
            [NSP_BIN, "experiment", *name.split(), "--quick", "--seeds", str(seeds), "--backend", "cpu", "--out", str(d)],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert p.returncode == 0, p.stderr
        out[name] = d
    return out


def recompute(folder):
    return subprocess.run([sys.executable, str(SCRIPT), str(folder)], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_marks_recompute_from_the_data(outputs, name):
    p = recompute(outputs[name])
    assert p.returncode == 0, p.stdout + p.stderr
    seeds, marks = EXPERIMENTS[name]
    for mark in marks:
        lines = [l for l in p.stdout.splitlines() if f" {mark}: " in l]
        assert len(lines) == seeds, (mark, p.stdout)
        assert all(l.endswith(" ok") for l in lines), lines


def tampered(outputs, name, tmp_path):
    """A copy of an experiment's output whose first seed's data can be edited."""
    d = tmp_path / name
    shutil.copytree(outputs[name], d)
    seed = sorted(os.listdir(d / "data"))[0]
    return d, d / "data" / seed


def edit(path, change):
    a = np.load(path)
    change(a)
    np.save(path, a)


def differs(p, mark):
    return p.returncode == 1 and any(f" {mark}: " in l and l.endswith("DIFFERS") for l in p.stdout.splitlines())


def test_swapped_responses_are_caught(outputs, tmp_path):
    d, data = tampered(outputs, "self_org", tmp_path)

    def swap(a):  # the epoch-35 responses of images 0 and 1 trade places
        a[1, [0, 1]] = a[1, [1, 0]]

    edit(data / "net_input.npy", swap)
    assert differs(recompute(d), "nn_accuracy")


def test_a_control_not_made_as_documented_is_caught(outputs, tmp_path):
    d, data = tampered(outputs, "self_org", tmp_path)
    p = recompute(d)
    checks = [l for l in p.stdout.splitlines() if " check: " in l]
    assert len(checks) == 3 * EXPERIMENTS["self_org"][0] and all(l.endswith(" ok") for l in checks), checks
    # Shuffled weights that are not the trained row permuted.
    edit(data / "shuffled_weights.npy", lambda a: a.__setitem__((0, slice(0, 10)), 0.5))
    # A feed-forward part that is not the image through the weights.
    edit(data / "feedforward.npy", lambda a: a.__imul__(1.01))
    p = recompute(d)
    failing = [l for l in p.stdout.splitlines() if l.endswith("FAILS")]
    assert p.returncode == 1 and len(failing) == 2, p.stdout


def test_a_moved_lattice_is_caught(outputs, tmp_path):
    d, data = tampered(outputs, "bubbles", tmp_path)
    # The sheet after the drift control shifted by two nodes.
    edit(data / "lattice.npy", lambda a: a.__setitem__(1, np.roll(a[1], 2, axis=1)))
    assert differs(recompute(d), "stationary_drift_per_100")


@pytest.mark.parametrize("forged", ["scaled", 0, None, "missing", {}])
def test_a_torus_error_against_another_prediction_is_caught(outputs, tmp_path, forged):
    d, _ = tampered(outputs, "bubbles", tmp_path)
    # The report's torus prediction 2 % off what its relative error used,
    # or gone while the error stays.
    path = d / "report.json"
    report = json.loads(path.read_text())
    row = report["per_seed"][0]
    if forged == "scaled":
        row["spacing_torus_predicted"] *= 1.02
    elif forged == "missing":
        del row["spacing_torus_predicted"]
    else:
        row["spacing_torus_predicted"] = forged
    path.write_text(json.dumps(report))
    p = recompute(d)
    if forged == "missing":  # a row without one of the report's marks: damaged
        assert p.returncode == 2 and "lacks spacing_torus_predicted" in p.stderr, p.stderr
    else:
        assert differs(p, "spacing_torus_relative_error")


@pytest.mark.parametrize("damage", ["mark_lacking", "mark_a_string", "huge_literal", "empty_npy", "complex_npy", "three_axes", "sender_three_axes", "means_cut_short", "study_unlisted"])
def test_damaged_neurobot2_output_is_exit_2(outputs, tmp_path, damage):
    # What a hostile battery found passing (exit 0) or failing with a
    # traceback: each is a damaged report or data, exit 2, no traceback.
    name = "neurobot2 --calibration homeostatic" if damage == "study_unlisted" else "neurobot2"
    d, data = tampered(outputs, name, tmp_path)
    path = d / "report.json"
    report = json.loads(path.read_text())
    row = report["per_seed"][0]
    if damage == "mark_lacking":
        del row["readout_r2"]
    elif damage == "mark_a_string":
        row["readout_r2"] = str(row["readout_r2"])
    elif damage == "empty_npy":
        (data / "area_means.npy").write_bytes(b"")
    elif damage == "complex_npy":
        edit(data / "sender.npy", lambda a: None)
        np.save(data / "sender.npy", np.load(data / "sender.npy").astype(np.complex128))
    elif damage == "three_axes":
        np.save(data / "area_means.npy", np.load(data / "area_means.npy")[:, :, None])
    elif damage == "sender_three_axes":
        np.save(data / "sender.npy", np.load(data / "sender.npy")[:, :, None])
    elif damage == "means_cut_short":
        np.save(data / "area_means.npy", np.load(data / "area_means.npy")[:, :-1])
    elif damage == "study_unlisted":
        del report["data"]["files"]["calibration_area_means.npy"]
    text = json.dumps(report)
    if damage == "huge_literal":
        text = text.replace(json.dumps(row["readout_r2"]), "1e400", 1)
    path.write_text(text)
    p = recompute(d)
    assert p.returncode == 2 and "Traceback" not in p.stderr, (p.returncode, p.stdout[-300:], p.stderr)


@pytest.mark.parametrize("forged", [10**400, float("nan"), float("-inf")])
def test_a_number_out_of_range_is_exit_2(outputs, tmp_path, forged):
    # A 400-digit number, or NaN / -Infinity (which JSON has not; Python's
    # json writes and reads them): a damaged report, exit 2.
    d, _ = tampered(outputs, "bubbles", tmp_path)
    path = d / "report.json"
    text = path.read_text()
    report = json.loads(text)
    report["per_seed"][0]["spacing_torus_predicted"] = forged
    path.write_text(json.dumps(report))
    p = recompute(d)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr


def test_areas_in_another_order_are_read_by_name(tmp_path):
    if not os.path.exists(NSP_BIN):
        pytest.skip(f"no nsp binary at {NSP_BIN}")
    # neurobot2 with its areas listed in another order (--set areas=...):
    # the rows of area_means.npy follow the model, and the recomputation
    # must find each area by its name, not by its place.
    model = json.loads((REPO / "assets" / "neurobot2.json").read_text())
    a = model["areas"]
    reordered = json.dumps([a[4], a[3], a[0], a[2], a[1]], separators=(",", ":"))
    d = tmp_path / "reordered"
    p = subprocess.run(
        [NSP_BIN, "experiment", "neurobot2", "--quick", "--seeds", "1", "--backend", "cpu",
         "--out", str(d), "--set", f"areas={reordered}"],
        capture_output=True, text=True, timeout=600,
    )
    assert p.returncode == 0, p.stderr
    r = recompute(d)
    assert r.returncode == 0, r.stdout + r.stderr
    assert any(" areas_visual_mean: " in l and l.endswith(" ok") for l in r.stdout.splitlines())


@pytest.mark.parametrize("form", ["both", "order_only", "description_only", "not_a_list", "twice", "null"])
def test_the_area_order_is_read_from_the_report(outputs, tmp_path, form):
    # report.json's area_order names area_means.npy's rows. Swapping visual
    # and motor in it must not pass: against the description it is exit 2,
    # alone it moves the recomputed means (DIFFERS); a report without it
    # (an older nsp) is read by the description.
    d, _ = tampered(outputs, "neurobot2", tmp_path)
    path = d / "report.json"
    report = json.loads(path.read_text())
    order = report["area_order"]
    assert {"visual", "motor", "sender"} <= set(order)
    i, j = order.index("visual"), order.index("motor")
    swapped = list(order)
    swapped[i], swapped[j] = swapped[j], swapped[i]
    if form == "description_only":
        del report["area_order"]
    elif form == "not_a_list":
        report["area_order"] = "visual"
    elif form == "null":
        report["area_order"] = None
    elif form == "twice":
        # A name twice and one more row named: the rows counted by name
        # would still match, with visual read from another row.
        report["area_order"] = ["visual"] + order
        report["data"]["files"]["area_means.npy"] = "the areas' mean outputs"
    else:
        report["area_order"] = swapped
    if form == "order_only":
        report["data"]["files"]["area_means.npy"] = "the areas' mean outputs"
    path.write_text(json.dumps(report))
    p = recompute(d)
    if form == "description_only":
        assert p.returncode == 0, p.stdout + p.stderr
    elif form == "order_only":
        assert differs(p, "areas_visual_mean"), p.stdout
    else:
        needle = "twice" if form == "twice" else "area_order"
        assert p.returncode == 2 and needle in p.stderr, p.stderr


def test_a_longer_trace_is_caught(outputs, tmp_path):
    d, data = tampered(outputs, "tracing", tmp_path)
    # Activity that never fades: every probe's trace is longer.
    edit(data / "feedback_activation.npy", lambda a: np.maximum.accumulate(a, axis=0, out=a))
    assert differs(recompute(d), "feedback_share")


def test_a_moving_sender_is_caught(outputs, tmp_path):
    d, data = tampered(outputs, "neurobot2", tmp_path)
    windows = np.load(data / "windows.npy")
    cycles = np.load(data / "cycles.npy")
    off = (cycles >= windows[1, 0]) & (cycles < windows[1, 1])

    def oscillate(a):
        a[off, 0] += 0.2 * np.sin(2 * np.pi * cycles[off] / 200.0)

    edit(data / "sender.npy", oscillate)
    assert differs(recompute(d), "oscillator_off_unexplained")


def test_missing_data_is_exit_2(outputs, tmp_path):
    d, data = tampered(outputs, "tracing", tmp_path)
    shutil.rmtree(data)
    p = recompute(d)
    assert p.returncode == 2 and "missing" in p.stderr
    assert recompute(tmp_path / "nowhere").returncode == 2


def test_damaged_data_or_report_is_exit_2_not_a_traceback(outputs, tmp_path):
    d, data = tampered(outputs, "self_org", tmp_path)
    net = data / "net_input.npy"
    net.write_bytes(net.read_bytes()[:200])  # truncated
    p = recompute(d)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    d, data = tampered(outputs, "self_org", tmp_path / "b")
    (data / "mine.npy").write_text("not an array")  # a user's file: not read
    report = json.loads((d / "report.json").read_text())
    assert recompute(d).returncode == 0
    report["per_seed"] = []
    (d / "report.json").write_text(json.dumps(report))
    p = recompute(d)
    assert p.returncode == 2 and "per_seed" in p.stderr, p.stderr
