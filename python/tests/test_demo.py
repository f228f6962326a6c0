"""python/demo.py: the envelope estimate on a synthetic signal, and an end-to-end run."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

import demo
from fmu_helpers import PARAMETER_START, expected_calculated_parameters


def test_oscillation_envelope_of_a_synthetic_signal():
    dt, period = 0.005, 2 * math.pi / 45.84
    t = np.arange(0.0, 10.0, dt)
    true_amplitude = 2e-3 * np.exp(-(((t - 5.0) / 1.5) ** 2))
    offset = 0.6e-3 + 2e-5 * t
    x = offset + true_amplitude * np.sin(2 * math.pi * t / period + 0.3)
    slow_mean, amplitude = demo.oscillation_envelope(x, dt, period)
    interior = slice(100, -100)
    # The window (one period) sees a little of the growing/decaying amplitude ahead.
    np.testing.assert_allclose(amplitude[interior], true_amplitude[interior], atol=1.5e-4)
    np.testing.assert_allclose(slow_mean[interior], offset[interior], atol=5e-5)
    assert np.max(amplitude) == pytest.approx(2e-3, rel=0.02)  # 27 samples per period
    assert np.max(x) > 2.5e-3  # the raw maximum includes the offset, the envelope does not


def test_oscillation_envelope_rejects_bad_arguments():
    with pytest.raises(ValueError):
        demo.oscillation_envelope(np.zeros(10), 0.0, 1.0)


def test_demo_end_to_end(fmu_path, model_description, tmp_path, capsys):
    summary = demo.main(["--fmu", str(fmu_path), "--out", str(tmp_path / "out")])
    printed = capsys.readouterr().out

    expected = expected_calculated_parameters(PARAMETER_START)
    assert summary.v_res == pytest.approx(expected["v_res"], rel=1e-12)
    assert 1.5e-3 < summary.peak_amplitude < 4e-3
    assert 0.95 * summary.v_res < summary.peak_speed < 1.1 * summary.v_res
    assert summary.F_min < summary.F_max

    assert "Resonance speed" in printed and "km/h" in printed
    assert f"{summary.v_res * 3.6:.2f} km/h" in printed
    assert f"{summary.peak_amplitude * 1e3:.3f} mm" in printed

    csv_path = tmp_path / "out" / demo.CSV_NAME
    with csv_path.open() as f:
        rows = list(csv.reader(f))
    outputs = [v.name for v in model_description.modelVariables if v.causality == "output"]
    assert rows[0] == ["time"] + outputs
    assert len(rows) == 1 + 20001
    table = np.array(rows[1:], dtype=float)
    assert np.all(np.isfinite(table))
    assert table[0, 0] == 0.0 and table[-1, 0] == pytest.approx(100.0)
    F = table[:, rows[0].index("F")]
    assert F.min() == summary.F_min and F.max() == summary.F_max

    png = (tmp_path / "out" / demo.PNG_NAME).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(png) > 20_000
