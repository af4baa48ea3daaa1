"""A calibration scan in a loop: the visual area's excitatory calibration
against its mean output and the motor area's.

    python examples/calibration_scan.py
"""
import numpy as np

import nsp

base = nsp.Model.builtin()
print("excitatory  visual_mean  motor_mean")
for exc in [0.5, 1.0, 2.0, 4.0, 8.0]:
    model = base.copy()
    model.set("areas.visual.calibration.excitatory", exc)
    sim = nsp.Simulation(model, backend="cpu", seed=1)
    rec = sim.run(400, record=["visual.output", "motor.output"], every=4, progress=False)
    late = slice(len(rec["cycles"]) // 2, None)  # the second half
    print(f"{exc:10.2f}  {rec['visual.output'][late].mean():11.3f}  {rec['motor.output'][late].mean():10.3f}")
