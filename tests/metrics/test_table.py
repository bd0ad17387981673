from egoaero.metrics.table import markdown, table_rows


def _block(sr, e=None, n=10):
    errors = dict.fromkeys(("E_r", "E_t", "E_j", "E_ft"), e)
    return {"SR": sr, "n_rollouts": n, **errors}


def test_rows_follow_the_papers_order_and_average_errors_over_demos_with_successes():
    rows = table_rows({"full": {"mug": _block(60.0, 2.0), "box": _block(20.0, 4.0), "bottle": _block(0.0)},
                       "retarget_only": {"mug": _block(0.0), "box": _block(10.0, 8.0)},
                       "mine": {"mug": _block(50.0, 1.0)},
                       "skipped": {"mug": {"n_rollouts": 0, "skipped": "build_task: no mesh"}}})
    assert [r["experiment"] for r in rows] == ["retarget_only", "full", "mine", "skipped"]
    full = rows[1]
    assert full["SR"] == 26.7 and full["E_t"] == 3.0 and full["demos"] == 3
    assert rows[0]["E_r"] == 8.0 and rows[3]["SR"] is None and rows[3]["E_t"] is None
    md = markdown(rows)
    assert md.splitlines()[2].startswith("| retarget_only | 2 | 8.00") and "| skipped | 0 | - |" in md
