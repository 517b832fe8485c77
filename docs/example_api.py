"""The vehicle from Python: the first 300 s of UDDS with each battery controller, side by side.

python3 docs/example_api.py
"""

import pandas as pd

from orchestrator.api import simulate

rows = []
for controller in ("pi", "wnn_pi", "rwnn_pi"):
    run = simulate("udds", ems="flc", battery_control=controller, stop_time_s=300.0)
    v_bus = run.steps["ultracapacitor.v_bus_v"]
    rows.append(
        {
            "controller": controller,
            "bus min (V)": v_bus.min(),
            "bus max (V)": v_bus.max(),
            "H2 (g)": run.summary["economy"]["h2_used_g"],
            "claims held": sum(c["holds"] for c in run.claims),
            "of": len(run.claims),
            "audit closes": all(b["closes"] for b in run.first_law_audit),
        }
    )
print(pd.DataFrame(rows).to_string(index=False))
