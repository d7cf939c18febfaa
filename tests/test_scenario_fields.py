"""Scenario fields from the command line (--set) and the sweep files, and the simple channel's pulse jitter."""

from __future__ import annotations

import subprocess
import sys

import h5py
import numpy as np
import pytest
from conftest import tiny_channel

from lbm.flowstats import summarize
from lbm.scenarios import SimpleChannel, TaperedChannel
from lbm.simulate import changed_parameters, simulate
from pipelines.run import scenario_overrides


def test_set_is_typed_as_the_dataclass_declares():
    got = scenario_overrides(SimpleChannel, ["u_inlet=0.05", "frames=12", "pulse_jitter=100", "A=3e-2"])
    assert got == {"u_inlet": 0.05, "frames": 12, "pulse_jitter": 100, "A": 0.03}
    assert isinstance(got["frames"], int) and isinstance(got["u_inlet"], float)
    assert scenario_overrides(TaperedChannel, ["taper_length=120"]) == {"taper_length": 120}


@pytest.mark.parametrize(
    "setting, message",
    [
        ("u_inlt=0.05", "no field 'u_inlt'"),
        ("taper_length=100", "no field 'taper_length'"),  # a tapered field, asked of the simple channel
        ("frames=2.5", "frames = '2.5': must be an integer"),
        ("u_inlet=fast", "must be a number"),
        ("u_inlet=nan", "finite"),
        ("u_inlet", "expected FIELD=VALUE"),
    ],
)
def test_set_refuses_by_name(setting, message):
    with pytest.raises(ValueError, match=message):
        scenario_overrides(SimpleChannel, [setting])


def test_pipeline_set_error_is_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "-m", "pipelines.simple_channel", "--quick", "--set", "u_inlet=-1", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "error: u_inlet = -1.0: must be a finite speed >= 0 lu/ts"
    ]
    assert not (out / "frames.h5").exists()


def test_pulse_jitter_varies_pulses_by_seed_on_the_switching_grid():
    base = SimpleChannel.quick()
    assert [base.pulse_on_time(k) for k in range(20)] == [base.pulse_on] * 20  # default: equal pulses
    assert SimpleChannel.quick(seed=3).inlet_phi(0).sum() == base.inlet_phi(0).sum()  # seed alone: no effect
    a, b = SimpleChannel.quick(pulse_jitter=250, seed=1), SimpleChannel.quick(pulse_jitter=250, seed=2)
    on_a = [a.pulse_on_time(k) for k in range(50)]
    g = a.inlet_switch_period()
    assert all(t % g == 0 and g <= t <= a.pulse_period - g and abs(t - a.pulse_on) <= 250 for t in on_a)
    assert len(set(on_a)) >= 3 and on_a != [b.pulse_on_time(k) for k in range(50)]
    assert on_a == [SimpleChannel.quick(pulse_jitter=250, seed=1).pulse_on_time(k) for k in range(50)]
    # the inlet follows the drawn on-times, step by step
    k = 7
    start = k * a.pulse_period
    open_steps = sum(a.inlet_phi(s)[a.ny // 2, 0] > 0 for s in range(start, start + a.pulse_period, g)) * g
    assert open_steps == on_a[k]
    with pytest.raises(ValueError, match="pulse_jitter"):
        SimpleChannel.quick(pulse_jitter=-5).params()


def test_frames_from_before_a_new_field_count_it_at_its_default():
    stored = SimpleChannel.quick().description()
    del stored["pulse_jitter"]
    assert changed_parameters(stored, SimpleChannel.quick()) == []
    assert changed_parameters(stored, SimpleChannel.quick(pulse_jitter=100)) == ["pulse_jitter: 0 -> 100"]


def test_mean_velocity_is_the_droplets_streamwise_speed(tmp_path):
    sc = tiny_channel(frames=14)
    simulate(sc, tmp_path, progress=False)
    stats = summarize(tmp_path / "frames.h5")
    with h5py.File(tmp_path / "frames.h5") as h5:
        truth = h5["truth"][()]
    v = []  # the same quantity, droplet by droplet
    for i in np.unique(truth["droplet_id"]):
        rows = truth[truth["droplet_id"] == i]
        for r0, r1 in zip(rows[:-1], rows[1:]):
            if r1["frame"] == r0["frame"] + 1 and not (r0["cut"] or r1["cut"]):
                v.append((r1["cx"] - r0["cx"]) / sc.steps_per_frame)
    assert len(v) >= 5
    assert stats["mean_velocity"] == pytest.approx(np.mean(v), rel=1e-6)
    assert 0.5 * sc.u_inlet < stats["mean_velocity"] < 2.0 * sc.u_inlet  # a droplet rides the mean flow
