"""The comparison matrix: every (cycle, EMS strategy, battery controller) run, one table."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from orchestrator.results.output_folder import OutputFolderError
from orchestrator.run import RunFailed, run_vehicle

COLUMNS = (
    "cycle",
    "ems",
    "battery_control",
    "completed",
    "claims_hold",
    "v_bus_min_v",
    "v_bus_max_v",
    "soc_bat_min_pct",
    "soc_bat_max_pct",
    "i_fc_max_a",
    "h2_used_g",
    "fc_efficiency_mean_pct",
    "audit_residual_pct",
    "wall_time_s",
    "failed_claims",
)


def _row(cycle, ems, control, summary) -> dict:
    t = summary.get("table", {})
    claims = summary.get("claims", [])
    audit = summary.get("energy_audit", {})
    return {
        "cycle": cycle,
        "ems": ems,
        "battery_control": control,
        "completed": summary["completed"],
        "claims_hold": f"{sum(c['holds'] for c in claims)}/{len(claims)}",
        "v_bus_min_v": t.get("v_bus_v", [None, None])[0],
        "v_bus_max_v": t.get("v_bus_v", [None, None])[1],
        "soc_bat_min_pct": t.get("soc_bat_pct", [None, None])[0],
        "soc_bat_max_pct": t.get("soc_bat_pct", [None, None])[1],
        "i_fc_max_a": t.get("i_fc_max_a"),
        "h2_used_g": t.get("h2_used_g"),
        "fc_efficiency_mean_pct": t.get("fc_efficiency_mean_pct"),
        "audit_residual_pct": 100 * audit["residual_fraction_of_traction"] if audit else None,
        "wall_time_s": summary.get("wall_time_s"),
        "failed_claims": "; ".join(c["name"] for c in claims if not c["holds"]) or summary.get("error") or "",
    }


def run_batch(
    matrix, make_config, out_dir: Path, progress=None, replace: bool = False, stop_requested=None
) -> pd.DataFrame:
    """Run each (cycle, ems, control) into ``out_dir/<cycle>_<ems>_<control>/`` and write
    ``comparison.csv`` and ``comparison.md``. When ``stop_requested()`` turns true the run under
    way ends as interrupted, no further run starts, and the table holds the runs done."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for k, (cycle, ems, control) in enumerate(matrix):
        if stop_requested is not None and stop_requested():
            break
        run_dir = out_dir / f"{Path(cycle).stem}_{ems}_{control}"
        try:
            summary = run_vehicle(
                make_config(cycle, ems, control), run_dir, replace=replace, stop_requested=stop_requested
            )
        except (RunFailed, ValueError, OutputFolderError) as exc:  # failed, or cannot be configured
            summary = {"completed": False, "error": str(exc).splitlines()[0]}
        rows.append(_row(Path(cycle).stem, ems, control, summary))
        if progress:
            progress(k + 1)
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table.to_csv(out_dir / "comparison.csv", index=False)
    (out_dir / "comparison.md").write_text(
        "# Comparison of cycles, EMS strategies and battery controllers\n\n" + table.to_markdown(index=False) + "\n"
    )
    return table
