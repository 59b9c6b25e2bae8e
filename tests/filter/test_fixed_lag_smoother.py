"""The eq. 3 smoother: weights, exactness on straight lines, streaming == windowed solve, offline solve."""

import numpy as np
import pytest

from nodes.filter.fixed_lag_smoother import (FixedLagSmoother, fixed_lag_weights, prediction_weights,
                                                smooth_offline)


def dense_solution(x, delta, m=None):
    """(M + Δ DᵀD)⁻¹ M x built here from the definition, independently of the module."""
    n = len(x)
    d = np.zeros((n - 2, n))
    for i in range(n - 2):
        d[i, i], d[i, i + 1], d[i, i + 2] = 1, -2, 1
    m = np.ones(n) if m is None else m
    return np.linalg.solve(np.diag(m) + delta * d.T @ d, m[:, None] * x.reshape(n, -1)).reshape(x.shape)


@pytest.mark.parametrize("window,lag,delta", [(15, 0, 10.0), (15, 4, 10.0), (9, 8, 3.0), (31, 2, 100.0)])
def test_weights_are_a_row_of_the_inverse_and_keep_lines(window, lag, delta):
    w = fixed_lag_weights(window, lag, delta)
    x = np.random.default_rng(0).normal(size=window)
    assert w @ x == pytest.approx(dense_solution(x, delta)[window - 1 - lag])
    assert w.sum() == pytest.approx(1.0)
    line = 0.3 + 0.07 * np.arange(window)
    assert w @ line == pytest.approx(line[window - 1 - lag], abs=1e-12)


def test_delta_zero_is_identity_and_larger_delta_smooths_more():
    assert fixed_lag_weights(7, 2, 0.0) == pytest.approx(np.eye(7)[4])
    gains = [np.sum(fixed_lag_weights(15, 4, d) ** 2) for d in (1.0, 10.0, 100.0)]
    assert gains[0] > gains[1] > gains[2]


def test_prediction_continues_a_line_and_holds_a_single_sample():
    w = prediction_weights(10, 10.0)
    line = 1.0 - 0.2 * np.arange(10)
    assert w @ line == pytest.approx(1.0 - 0.2 * 10, abs=1e-9)
    assert prediction_weights(1, 10.0) @ [4.2] == pytest.approx(4.2)
    assert prediction_weights(2, 10.0) @ [1.0, 2.0] == pytest.approx(3.0)


def test_bad_parameters_raise():
    with pytest.raises(ValueError):
        fixed_lag_weights(5, 5, 1.0)
    with pytest.raises(ValueError):
        fixed_lag_weights(5, 1, -1.0)


def test_streaming_equals_the_windowed_solve_including_start_up():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 2, 3))
    s = FixedLagSmoother((2, 3), window=8, lag=3, delta=5.0)
    outs = [s.push(v) for v in x]
    assert all(o is None for o in outs[:3])
    for t in range(3, 40):
        start = max(0, t - 7)
        want = dense_solution(x[start:t + 1], 5.0)[-1 - 3]
        np.testing.assert_allclose(outs[t], want, atol=1e-12)
    # prediction: the same problem with one more frame carrying no data
    seg = x[-8:]
    m = np.r_[np.ones(8), 0.0]
    want = dense_solution(np.concatenate([seg, np.zeros((1, 2, 3))]), 5.0, m)[-1]
    np.testing.assert_allclose(s.predict(), want, atol=1e-10)
    np.testing.assert_allclose(s.chronological(), seg)


def test_noise_is_reduced_by_the_sum_of_squared_weights():
    rng = np.random.default_rng(2)
    x = rng.normal(scale=0.01, size=(20000, 1))
    s = FixedLagSmoother((1,), window=15, lag=4, delta=10.0)
    out = np.array([s.push(v) for v in x][4 + 15:]).ravel()
    expected = 0.01 * np.sqrt(np.sum(fixed_lag_weights(15, 4, 10.0) ** 2))
    assert out.std() == pytest.approx(expected, rel=0.05)
    assert out.std() < 0.6 * 0.01


def test_offline_matches_dense_with_rejected_frames():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(50, 4))
    m = np.ones(50)
    m[[0, 7, 8, 30, 49]] = 0
    np.testing.assert_allclose(smooth_offline(x, 10.0, m), dense_solution(x, 10.0, m), atol=1e-9)
    np.testing.assert_allclose(smooth_offline(x, 3.0), dense_solution(x, 3.0), atol=1e-9)
    x[7] = np.nan  # a rejected frame's value is not used at all
    assert np.isfinite(smooth_offline(x, 10.0, m)).all()
