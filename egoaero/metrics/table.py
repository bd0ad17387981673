"""The paper's Table 1 as one comparison: per experiment row, E_r, E_t, E_j, E_ft and SR over the demos.

A row's SR is the mean of its demos' SR (every demo weighs the same); its errors are the means over the demos that
had a successful rollout (the appendix averages errors over successful rollouts only), None when none had one.
"""

from __future__ import annotations

from typing import Any

ERRORS = ("E_r", "E_t", "E_j", "E_ft")
# the paper's order: the ablations below the full method, the oracle asset last
ROW_ORDER = ("retarget_only", "only_hand_pose", "no_contact_opt", "full", "with_cad")


def table_rows(blocks: dict[str, dict[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Rows from {experiment: {demo: metrics-contract policy block}}, in ROW_ORDER then by name."""
    rows = []
    order = {name: i for i, name in enumerate(ROW_ORDER)}
    for name in sorted(blocks, key=lambda n: (order.get(n, len(order)), n)):
        demos = {d: b for d, b in blocks[name].items() if b and b.get("n_rollouts")}
        row: dict[str, Any] = {"experiment": name, "demos": len(demos),
                               "SR": round(sum(b["SR"] for b in demos.values()) / len(demos), 1) if demos else None}
        for k in ERRORS:
            vals = [b[k] for b in demos.values() if b.get(k) is not None]
            row[k] = round(sum(vals) / len(vals), 3) if vals else None
        row["per_demo_SR"] = {d: b["SR"] for d, b in sorted(demos.items())}
        rows.append(row)
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table (errors in degrees / centimetres, SR in percent)."""
    def cell(v: Any) -> str:
        return "-" if v is None else f"{v:.2f}" if isinstance(v, float) else str(v)

    lines = ["| experiment | demos | E_r (deg) | E_t (cm) | E_j (cm) | E_ft (cm) | SR (%) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join(cell(r[k]) for k in ("experiment", "demos", *ERRORS, "SR")) + " |")
    return "\n".join(lines) + "\n"
