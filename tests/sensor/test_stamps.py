"""Device clock → Unix stamps (StampClock), with a simulated device clock."""

from __future__ import annotations

import numpy as np
import pytest

from nodes.sensor.device import StampClock


def _run(clock, device_period_us, host_period, n, start=1000.0, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        host = start + k * host_period + abs(rng.normal(0, jitter))
        out.append((host, clock.stamp((k + 1) * device_period_us, now=host)))
    return np.array(out)


def test_recording_keeps_the_recorded_timing_exactly():
    r = _run(StampClock(), 33000, 0.005, 100)  # played 6.6x faster than recorded
    assert np.diff(r[:, 1]) == pytest.approx(np.full(99, 0.033))


def test_live_clock_that_runs_slow_stays_near_host_time():
    """The Dummy device stamps 33.0 ms per frame but delivers every 33.2 ms: 0.6 % slow."""
    r = _run(StampClock(track_drift=True), 33000, 0.0332, 30 * 120, jitter=0.002)  # two minutes
    lag = r[:, 0] - r[:, 1]
    assert abs(np.median(lag[-300:])) < 0.003      # untracked: 0.7 s behind by now, and growing
    assert np.all(np.diff(r[:, 1]) > 0)
    assert np.median(np.diff(r[-300:, 1])) == pytest.approx(0.0332, abs=2e-4)  # follows the real rate
    assert np.std(np.diff(r[-300:, 1])) < 0.0005   # much smoother than the 2 ms host jitter


def test_backwards_jump_reanchors_without_going_back():
    c = StampClock()
    a = c.stamp(5_000_000, now=100.0)
    b = c.stamp(33_000, now=100.01)  # the recording looped
    assert b > a and b == pytest.approx(a + 1 / 30)


def test_reset_anchors_at_the_next_frame():
    c = StampClock(track_drift=True)
    c.stamp(900_000, now=50.0)
    c.reset()
    assert c.stamp(33_000, now=60.0) == pytest.approx(60.0)


def test_same_frame_same_stamp():
    c = StampClock(track_drift=True)
    a = c.stamp(33_000, now=10.0)
    assert c.stamp(33_000, now=10.004) == a
    assert c.stamp(66_000, now=10.04) > a
