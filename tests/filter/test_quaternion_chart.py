"""Rotation helpers against scipy, and the local chart's properties."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nodes.filter import quaternion_chart as qc


def q_of(r):
    return r.as_quat(scalar_first=True)


def test_log_exp_multiply_match_scipy_including_near_zero_and_near_pi():
    v = Rotation.random(200, random_state=1).as_rotvec()
    v[:3] = [[1e-12, 0, 0], [0, 1e-9, 2e-9], [0, 0, 0]]
    v[3] = [np.pi - 1e-7, 0, 0]
    r = Rotation.from_rotvec(v)
    q = q_of(r)
    np.testing.assert_allclose(np.abs(np.sum(qc.exp(v) * q, axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(qc.exp(v), axis=1), 1.0, atol=1e-12)
    got = qc.log(q)
    ref = r.as_rotvec()
    assert np.allclose(got, ref, atol=1e-9)
    np.testing.assert_allclose(qc.log(-q), got, atol=1e-12)
    a, b = Rotation.random(50, random_state=2), Rotation.random(50, random_state=3)
    prod = qc.multiply(q_of(a), q_of(b))
    assert np.allclose(np.abs(np.sum(prod * q_of(a * b), axis=1)), 1.0, atol=1e-12)


def test_sign_continuity_removes_flips_and_keeps_rotations():
    r = Rotation.from_rotvec(np.linspace(0, 6 * np.pi, 300)[:, None] * [0, 0.6, 0.8])
    q = q_of(r)
    flipped = q * np.where(np.random.default_rng(4).random(300) < 0.3, -1, 1)[:, None]
    fixed = qc.sign_continuous(flipped)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=1) >= 0)
    assert np.allclose(np.abs(np.sum(fixed * q, axis=1)), 1.0)


def test_uniform_rotation_through_the_anchor_is_a_line_in_the_chart():
    axis = np.array([0.2, -0.5, 0.84])
    axis /= np.linalg.norm(axis)
    base = Rotation.from_rotvec([0.3, 1.0, -2.0])
    t = np.arange(20) * 0.08
    r = base * Rotation.from_rotvec(t[:, None] * axis)
    chart = qc.LocalChart(q_of(base)[None].repeat(1, axis=0))
    v = np.stack([chart.to_chart(q_of(ri)[None])[0] for ri in r])
    np.testing.assert_allclose(np.diff(v, 2, axis=0), 0.0, atol=1e-12)
    back = chart.from_chart(v[-1:])
    assert abs(np.dot(back[0], q_of(r[-1]))) == pytest.approx(1.0, abs=1e-12)


def test_reanchor_keeps_the_represented_rotations():
    rots = Rotation.random(12, random_state=5)
    chart = qc.LocalChart(q_of(Rotation.random(3, random_state=6)))
    history = np.stack([chart.to_chart(q_of(rots[i * 3:(i + 1) * 3])) for i in range(4)])  # (4, 3, 3)
    before = np.stack([chart.from_chart(h) for h in history])
    new = chart.anchors.copy()
    which = np.array([True, False, True])
    new[which] = q_of(Rotation.random(2, random_state=7))
    chart.reanchor(which, new, history)
    after = np.stack([chart.from_chart(h) for h in history])
    np.testing.assert_allclose(np.abs(np.sum(before * after, axis=-1)), 1.0, atol=1e-10)
    np.testing.assert_allclose(chart.anchors[which], new[which])
