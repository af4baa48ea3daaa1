"""Run Neurobot II and plot the arm's joint angles (needs matplotlib).

    python examples/arm_angles.py [CYCLES] [OUT.png]
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import nsp

cycles = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
out = sys.argv[2] if len(sys.argv) > 2 else "arm_angles.png"

sim = nsp.Simulation(nsp.Model.builtin(), backend="auto")
print(sim.engine_note)
rec = sim.run(cycles, record="sender.output", every=2)
angles = rec["arm.angles"]
fig, ax = plt.subplots(figsize=(8, 3))
for j in range(angles.shape[1]):
    ax.plot(rec["cycles"], angles[:, j], label=f"joint {j}")
ax.set_xlabel("cycle")
ax.set_ylabel("angle (rad)")
ax.legend()
fig.tight_layout()
fig.savefig(out, dpi=120)
print(f"{out}: {angles.shape[0]} frames")
