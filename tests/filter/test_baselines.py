"""The benchmark baselines behave as documented (so that comparisons against them are fair)."""

import numpy as np

from tests.benchmarks.filter_baselines import HOLT_PRESETS, HoltParams, KinectHoltFilter, OneEuroPositions


def test_holt_follows_a_constant_and_lets_a_spike_through():
    f = KinectHoltFilter(HOLT_PRESETS["default"])
    x = np.full((15, 3), 0.5)
    for _ in range(20):
        out = f.step(x)
    np.testing.assert_allclose(out, x, atol=1e-9)
    spike = x.copy()
    spike[3] += 0.3
    out = f.step(spike)
    # the deviation clamp keeps the output within max_deviation (4 cm) of the raw spike
    assert np.linalg.norm(out[3] - spike[3]) <= 0.04 + 1e-9


def test_holt_without_jitter_or_clamp_is_holt_double_exponential():
    p = HoltParams(0.5, 0.5, 0.0, 1e-9, 1e9)
    f = KinectHoltFilter(p)
    xs = [np.array([[t * 0.01, 0, 0]]) for t in range(6)]
    outs = [f.step(x) for x in xs]
    # by hand: s1 = (x1+x0)/2, b1 = 0.5 (s1 - s0); s2 = 0.5 x2 + 0.5 (s1 + b1)
    s0, b0 = 0.0, 0.0
    s1 = 0.005
    b1 = 0.5 * (s1 - s0) + 0.5 * b0
    s2 = 0.5 * 0.02 + 0.5 * (s1 + b1)
    assert outs[1][0, 0] == np.float64(s1)
    assert abs(outs[2][0, 0] - s2) < 1e-12


def test_one_euro_reference_package_smooths_noise():
    rng = np.random.default_rng(0)
    f = OneEuroPositions(1, 30.0)
    x = 1.0 + rng.normal(scale=0.01, size=(300, 1, 3))
    y = np.array([f.step(v, i / 30) for i, v in enumerate(x)])
    assert y[100:].std() < 0.5 * x[100:].std()
