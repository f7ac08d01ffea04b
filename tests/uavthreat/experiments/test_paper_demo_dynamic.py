"""Tests of uavthreat.experiments.paper_demo.dynamic: the Figures 6.7/6.8 demo step."""

from __future__ import annotations

from uavthreat.experiments.paper_demo.dynamic import dynamic_demo_step
from uavthreat.experiments.paper_demo.run import DEMO_STEPS


def test_demo_dynamic__registered_once_in_the_demo():
    assert DEMO_STEPS.count(dynamic_demo_step) == 1


def test_demo_dynamic__writes_both_figures_and_rows(tmp_path):
    (section,) = dynamic_demo_step(tmp_path, seed=0)
    assert section.files == ["fig6_7.png", "fig6_8.png"]
    for name in section.files:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    rows = {r["case"]: r for r in section.rows}
    assert rows["Fig 6.7"]["report step"] == 8 and rows["Fig 6.8"]["report step"] == 13
    assert rows["Fig 6.7"]["paper report cell"] == "(23, 22)"
    for r in rows.values():
        # replanning pays: the initial plan now runs through the new threats
        assert r["survival of flown path"] > r["survival staying on initial plan"]
        assert r["flown moves"] != r["initial moves"]
