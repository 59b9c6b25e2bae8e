"""Pose filter: rotations smoothed as rotations (through ±π, sign flips), outliers, bad input."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from messages.types import FLAG_INVALID_INPUT, FLAG_OUTLIER, FLAG_PREDICTED
from nodes.filter import PoseFilter, PoseFilterConfig

from .synthetic import angle_between, rotating_joints


def run(filt, q, t):
    outs = []
    for i in range(len(q)):
        o = filt.step(q[i], t[i], tag=i)
        if o is not None:
            outs.append(o)
    return outs


@pytest.mark.parametrize("lag", [0, 2, 4, 8])
def test_uniform_rotation_passes_exactly_at_every_lag(lag):
    """Constant angular velocity (several full turns) is a line in the chart: no lag, no error."""
    t = np.arange(120) / 30.0
    axis = np.array([0.6, 0.0, 0.8])
    r = Rotation.from_rotvec([0.1, 0.2, 0.3]) * Rotation.from_rotvec((4.0 * t)[:, None] * axis)
    q = r.as_quat(scalar_first=True)[:, None]
    root = np.c_[0.5 * t, 0 * t, 1 + 0 * t]
    outs = run(PoseFilter(1, PoseFilterConfig(lag=lag)), q, root)
    assert [o.tag for o in outs] == list(range(len(q) - lag))
    got = np.array([o.rotations[0] for o in outs])
    assert angle_between(got, q[:len(outs), 0]).max() < 1e-9
    assert np.abs(np.array([o.root_translation for o in outs]) - root[:len(outs)]).max() < 1e-9
    assert all(o.flags == 0 for o in outs)


def test_noise_is_reduced_and_sign_flips_do_not_matter():
    rng = np.random.default_rng(0)
    truth = rotating_joints(300, 5)
    noise = Rotation.from_rotvec(rng.normal(scale=0.03, size=(300 * 5, 3))).as_quat(scalar_first=True)
    from nodes.filter.quaternion_chart import multiply
    noisy = multiply(truth.reshape(-1, 4), noise).reshape(truth.shape)
    flipped = noisy * np.where(rng.random((300, 5, 1)) < 0.5, -1.0, 1.0)
    root = np.zeros((300, 3))
    outs_a = run(PoseFilter(5, PoseFilterConfig(lag=4)), noisy, root)
    outs_b = run(PoseFilter(5, PoseFilterConfig(lag=4)), flipped, root)
    a = np.array([o.rotations for o in outs_a])
    b = np.array([o.rotations for o in outs_b])
    assert angle_between(a, b).max() < 1e-9
    raw_err = angle_between(noisy[:len(a)], truth[:len(a)])[20:].mean()
    err = angle_between(a, truth[:len(a)])[20:].mean()
    assert err < 0.6 * raw_err
    assert not any(o.flags & FLAG_OUTLIER for o in outs_a)


def test_a_wrong_rotation_is_rejected_and_replaced_by_the_prediction():
    truth = rotating_joints(90, 4, seed=1)
    q = truth.copy()
    q[50, 2] = (Rotation.from_quat(q[50, 2], scalar_first=True) * Rotation.from_rotvec([0, 1.6, 0])).as_quat(
        scalar_first=True)
    outs = run(PoseFilter(4, PoseFilterConfig(lag=2)), q, np.zeros((90, 3)))
    o = outs[50]
    assert o.tag == 50
    assert o.flags & FLAG_OUTLIER and o.joint_flags[2] & FLAG_OUTLIER and o.joint_flags[2] & FLAG_PREDICTED
    assert not o.joint_flags[[0, 1, 3]].any()
    assert np.degrees(angle_between(o.rotations[2], truth[50, 2])) < 2.0
    assert sum(bool(x.flags & FLAG_OUTLIER) for x in outs) == 1


def test_bad_rotations_are_flagged_and_never_propagate():
    truth = rotating_joints(60, 3, seed=2)
    q = truth.copy()
    q[20, 0] = np.nan
    q[21, 1] = 0.0
    q[22, 2] *= 2.0            # not unit: normalised and flagged
    q[23, :] = np.inf          # a whole frame unusable
    root = np.zeros((60, 3))
    root[24] = np.nan
    outs = run(PoseFilter(3, PoseFilterConfig(lag=0)), q, root)
    by_tag = {o.tag: o for o in outs}
    for o in outs:
        assert np.isfinite(o.rotations).all() and np.isfinite(o.root_translation).all()
        np.testing.assert_allclose(np.linalg.norm(o.rotations, axis=1), 1.0, atol=1e-9)
    assert by_tag[20].joint_flags[0] & FLAG_INVALID_INPUT and by_tag[20].joint_flags[0] & FLAG_PREDICTED
    assert by_tag[21].joint_flags[1] & FLAG_INVALID_INPUT
    assert by_tag[22].joint_flags[2] == FLAG_INVALID_INPUT
    assert np.degrees(angle_between(by_tag[22].rotations[2], truth[22, 2])) < 2.0
    assert (by_tag[23].joint_flags & FLAG_PREDICTED).all()
    assert by_tag[24].flags & FLAG_INVALID_INPUT
    for k in (20, 21, 23):
        assert np.degrees(angle_between(by_tag[k].rotations, truth[k])).max() < 3.0


def test_nothing_to_start_from_returns_none_then_recovers():
    f = PoseFilter(2, PoseFilterConfig(lag=0))
    assert f.step(np.full((2, 4), np.nan), np.zeros(3)) is None
    o = f.step(np.array([[1.0, 0, 0, 0]] * 2), np.zeros(3), tag="x")
    assert o.tag == "x" and o.flags == 0


def test_gap_fill_and_flush_emit_every_real_frame_once_in_order():
    truth = rotating_joints(40, 2, seed=3)
    f = PoseFilter(2, PoseFilterConfig(lag=4))
    tags = []
    for i in range(40):
        if i in (10, 11):
            tags += [o.tag for o in f.fill(1)]
            continue
        o = f.step(truth[i], np.zeros(3), tag=i)
        if o is not None:
            tags.append(o.tag)
    tags += [o.tag for o in f.flush()]
    assert tags == [i for i in range(40) if i not in (10, 11)]
