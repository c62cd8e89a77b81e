"""The sample walk log (sample_logs/): gridmap's per-cell rule against elevation_mapping's
sequential per-point order inside the whole pipeline, both compared with the log's ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from test_mapping_measurement import sequential_reference

from gridmap.mapping import mapper as mapper_module

SAMPLE_LOGS = Path(__file__).resolve().parent.parent / "sample_logs"


def _replay(config: Path):
    from gridmap.replay import Replay, ReplayOptions

    run = Replay(ReplayOptions(log=SAMPLE_LOGS / "sample_walk.bag", config=config))
    run.run()
    return run.mapper.raw_map


@pytest.mark.slow
def test_sample_walk_vectorized_vs_sequential(tmp_path, monkeypatch, capsys):
    if not (SAMPLE_LOGS / "sample_walk.bag").is_file():
        pytest.skip("sample log absent")
    params = yaml.safe_load((SAMPLE_LOGS / "mapping.yaml").read_text())
    params["enable_visibility_cleanup"] = False  # the sequential stand-in keeps no scan layers
    config = tmp_path / "mapping.yaml"
    config.write_text(yaml.safe_dump(params))

    vectorized = _replay(config)
    from gridmap.mapping.measurement_update import UpdateCounts

    def sequential(layers, cells, z, variances, colors, **kw):
        before = np.isfinite(layers["elevation"]).copy()
        sequential_reference(
            layers,
            cells,
            np.asarray(z, np.float64),
            np.asarray(variances, np.float64),
            t=kw["time_now"],
            p=kw["params"],
        )
        new = np.isfinite(layers["elevation"]) & ~before
        for name in ("horizontal_variance_x", "horizontal_variance_y"):
            layers[name][new] = kw["params"].min_horizontal_variance
        layers["horizontal_variance_xy"][new] = 0.0
        return UpdateCounts(points=len(cells), points_used=len(cells), cells=int(new.sum()))

    monkeypatch.setattr(mapper_module, "measurement_update", sequential)
    reference = _replay(config)

    from rosbags.highlevel import AnyReader

    with AnyReader([SAMPLE_LOGS / "sample_walk.bag"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/ground_truth"]
        ((conn, _, raw),) = list(reader.messages(conns))
        truth_msg = reader.deserialize(raw, conn.msgtype)
    from gridmap.io.grid_map_msg import message_to_grid_map

    truth = message_to_grid_map(truth_msg)
    results = {}
    for name, raw_map in (("vectorized", vectorized), ("sequential", reference)):
        x, y = raw_map.cell_positions()
        e = raw_map.get("elevation")
        ok = np.isfinite(e)
        z_true = truth.at_positions("elevation", np.stack([x[ok], y[ok]], axis=1))
        err = e[ok] - z_true
        good = np.isfinite(err)
        results[name] = (e, float(np.sqrt(np.mean(err[good] ** 2))), float(np.mean(err[good])))
    both = np.isfinite(results["vectorized"][0]) & np.isfinite(results["sequential"][0])
    diff = np.abs(results["vectorized"][0] - results["sequential"][0])[both]
    with capsys.disabled():
        print(
            f"\n[mapping] sample walk (41 clouds): raw elevation vs /ground_truth: vectorized RMSE "
            f"{results['vectorized'][1] * 1e3:.1f} mm (bias {results['vectorized'][2] * 1e3:+.1f}"
            f" mm), sequential per-point order RMSE {results['sequential'][1] * 1e3:.1f} mm "
            f"(bias {results['sequential'][2] * 1e3:+.1f} mm); |vectorized − sequential| median "
            f"{np.median(diff) * 1e3:.1f} mm, 95th pct {np.percentile(diff, 95) * 1e3:.1f} mm over "
            f"{int(both.sum())} cells"
        )
    assert both.sum() > 1000
    assert results["vectorized"][1] <= results["sequential"][1] * 1.1
