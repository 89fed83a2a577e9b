"""tot_control: the figure and metrics writer used by ``tot-bench track``."""

from __future__ import annotations

import json

from tot_control.figures import write_paper_figures


def test_write_paper_figures(tmp_path):
    paths = write_paper_figures(tmp_path, sweep=False)
    pngs = [p for p in paths if p.suffix == ".png"]
    assert len(pngs) >= 10
    for p in pngs:
        assert p.exists() and p.stat().st_size > 10_000
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {"fig4_sim1_smc.png", "fig6_sim2_sliding.png", "fig8_sim3_sliding.png"} <= {
        p.name for p in pngs}
    data = json.loads(paths[-1].read_text())
    runs = data["runs"]
    assert runs["sim1_smc"]["max_heading_error"] <= 1e-3
    assert runs["sim2_smc"]["max_abs_s"] < 0.06
    assert runs["sim3_stsmc"]["max_abs_s"] < 0.055
    assert data["chattering_ratio_smc_sign_over_stsmc"] >= 10.0
    assert "sim2_pid" in runs and "derating_sweep" not in data
    assert data["choices"]["derating"] == 0.4
