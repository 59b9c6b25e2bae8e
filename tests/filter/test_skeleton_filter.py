"""Skeleton filter on synthetic motion with known truth: swaps, snaps, garbage frames, bad joints."""

import numpy as np
import pytest

from messages.joint_sets import J, NITE15_MIRROR
from messages.types import FLAG_INVALID_INPUT, FLAG_LOW_CONFIDENCE, FLAG_OUTLIER, FLAG_PREDICTED
from nodes.filter import SkeletonFilter, SkeletonFilterConfig
from nodes.filter.joint_consistency import detect_swaps, unswap

from .synthetic import moving_skeleton


def run(filt, x, conf=None):
    outs = []
    for i in range(len(x)):
        o = filt.step(x[i], None if conf is None else conf[i], tag=i)
        if o is not None:
            outs.append(o)
    return outs + filt.flush()


def corrupt(truth, seed=0, every=17):
    """Noise plus a wrong frame every ``every`` frames, cycling through the kinds."""
    rng = np.random.default_rng(seed)
    x = truth + rng.normal(scale=0.004, size=truth.shape)
    kinds = {}
    for n, t in enumerate(range(30, len(x), every)):
        kind = ("swap_arms", "swap_legs", "snap", "garbage")[n % 4]
        if kind == "swap_arms":
            arm = [J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"]]
            x[t] = unswap(x[t], np.array(arm))
        elif kind == "swap_legs":
            x[t] = unswap(x[t], np.array([J["L_KNEE"], J["L_FOOT"]]))
        elif kind == "snap":
            j = rng.choice([J["L_HAND"], J["R_HAND"], J["L_FOOT"], J["R_FOOT"]])
            d = rng.normal(size=3)
            x[t, j] += 0.2 * d / np.linalg.norm(d)
        else:
            x[t] = x[t].mean(axis=0) + rng.normal(scale=0.5, size=(15, 3))
        kinds[t] = kind
    return x, kinds


def test_wrong_frames_are_found_and_nothing_else():
    truth = moving_skeleton(600, seed=1)
    x, kinds = corrupt(truth, seed=1)
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=4)), x)
    assert [o.tag for o in outs] == list(range(600))
    flagged = {o.tag for o in outs if o.flags & FLAG_OUTLIER}
    assert set(kinds) <= flagged
    assert len(flagged - set(kinds)) <= 0.01 * 600


def test_filtered_positions_beat_the_raw_ones():
    truth = moving_skeleton(600, seed=2)
    x, _ = corrupt(truth, seed=2)
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=4)), x)
    y = np.array([o.positions for o in outs])
    raw_err = np.linalg.norm(x - truth, axis=2)
    err = np.linalg.norm(y - truth, axis=2)
    assert err.max() < 0.05                       # no wrong frame gets through
    assert raw_err.max() > 0.3
    assert np.median(err) < 0.8 * np.median(raw_err)


def test_a_swap_is_undone_from_the_measurement():
    truth = moving_skeleton(80, seed=3)
    x = truth.copy()
    x[60] = unswap(x[60], np.array([J["L_HIP"], J["L_KNEE"], J["L_FOOT"]]))
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=0, smooth=False)), x)
    o = outs[60]
    assert o.flags & FLAG_OUTLIER
    legs = [J[n] for n in ("L_HIP", "L_KNEE", "L_FOOT", "R_HIP", "R_KNEE", "R_FOOT")]
    assert (o.joint_flags[legs] & FLAG_OUTLIER).all()
    np.testing.assert_allclose(o.positions, truth[60], atol=1e-9)   # the swapped-back measurement


def test_detect_swaps_sees_only_real_swaps():
    x = moving_skeleton(1, seed=4)[0]
    assert detect_swaps(x, x).size == 0
    assert set(detect_swaps(unswap(x, np.array([J["L_HAND"]])), x)) == {J["L_HAND"]}
    assert np.asarray(NITE15_MIRROR)[J["L_HAND"]] == J["R_HAND"]


def test_missing_joints_are_predicted_and_flagged_never_nan():
    truth = moving_skeleton(100, seed=5)
    x = truth.copy()
    x[40:44, J["L_HAND"]] = np.nan
    x[50, J["HEAD"]] = 0.0          # "not tracked"
    x[60] = np.inf
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=2)), x)
    assert len(outs) == 100
    for o in outs:
        assert np.isfinite(o.positions).all()
    for t in range(40, 44):
        assert outs[t].joint_flags[J["L_HAND"]] & FLAG_INVALID_INPUT
        assert outs[t].joint_flags[J["L_HAND"]] & FLAG_PREDICTED
        assert outs[t].confidence[J["L_HAND"]] == 0.0
        assert np.linalg.norm(outs[t].positions[J["L_HAND"]] - truth[t, J["L_HAND"]]) < 0.05
    assert outs[50].joint_flags[J["HEAD"]] & FLAG_INVALID_INPUT
    assert (outs[60].joint_flags & FLAG_PREDICTED).all()
    assert np.linalg.norm(outs[60].positions - truth[60], axis=1).max() < 0.03


def test_low_confidence_is_flagged_and_narrows_the_gate():
    truth = moving_skeleton(80, seed=6)
    x = truth.copy()
    conf = np.ones((80, 15))
    conf[50, J["R_FOOT"]] = 0.0
    x[50, J["R_FOOT"]] += (0.03, 0.0, 0.0)   # below the gate floor of 4 cm, yet above half of it
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=0)), x, conf)
    o = outs[50]
    assert o.joint_flags[J["R_FOOT"]] & FLAG_LOW_CONFIDENCE
    assert o.joint_flags[J["R_FOOT"]] & FLAG_OUTLIER
    x2 = truth.copy()
    x2[50, J["R_FOOT"]] += (0.03, 0.0, 0.0)
    outs2 = run(SkeletonFilter(SkeletonFilterConfig(lag=0)), x2)
    assert not outs2[50].flags & FLAG_OUTLIER


def test_a_real_jump_is_reacquired():
    """The performer steps sideways for good: after max_rejected frames the filter follows."""
    truth = moving_skeleton(120, seed=7)
    truth[60:] += (0.5, 0.0, 0.0)
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=0, max_rejected=6)), truth)
    y = np.array([o.positions for o in outs])
    assert np.linalg.norm(y[80:] - truth[80:], axis=2).max() < 0.05


@pytest.mark.parametrize("lag", [0, 4])
def test_uniform_motion_is_not_delayed(lag):
    t = np.arange(60)[:, None, None] / 30.0
    from .synthetic import REST
    truth = REST[None] + t * np.array([0.3, 0.05, -0.2])
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=lag)), truth)
    y = np.array([o.positions for o in outs])
    assert np.abs(y[:60 - lag] - truth[:60 - lag]).max() < 1e-9


def test_joints_at_rest_are_smoothed_harder_without_delaying_motion():
    rng = np.random.default_rng(8)
    from .synthetic import REST
    still = REST[None] + rng.normal(scale=0.003, size=(300, 15, 3))
    jitter = {}
    for name, cfg in {"plain": dict(rest_delta=None), "adaptive": dict(rest_delta=40.0),
                      "delta 40": dict(delta=40.0, rest_delta=None)}.items():
        outs = run(SkeletonFilter(SkeletonFilterConfig(lag=4, **cfg)), still)
        y = np.array([o.positions for o in outs])[20:]
        jitter[name] = np.linalg.norm(np.diff(y, 2, axis=0), axis=2).mean()
    # at rest the adaptive filter is the Δ = 40 one (within the blend's own wobble)
    assert jitter["adaptive"] < 0.9 * jitter["plain"]
    assert jitter["adaptive"] < 1.1 * jitter["delta 40"]


def test_crossed_limbs_on_the_first_frame_are_uncrossed():
    from nodes.filter.joint_consistency import crossed_limbs
    x = moving_skeleton(1, seed=9)[0]
    from .synthetic import REST
    x = REST.copy()
    assert crossed_limbs(x).size == 0
    legs = unswap(x, np.array([J["L_KNEE"], J["L_FOOT"]]))
    assert set(crossed_limbs(legs)) == {J["L_KNEE"], J["L_FOOT"]}
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=0)), np.stack([legs] + [x] * 5))
    assert outs[0].flags & FLAG_OUTLIER
    np.testing.assert_allclose(outs[0].positions, x)


@pytest.mark.parametrize("offset", [0.12, 0.2, 0.4])
def test_a_short_snap_is_flagged_whole_and_nothing_after_it(offset):
    """A hand displaced rigidly for two frames, then back: both frames flagged, whatever the size
    of the jump relative to the gate (small jumps are first taken back as motion, then reverted)."""
    truth = moving_skeleton(120, seed=10)
    x = truth + np.random.default_rng(1).normal(scale=0.003, size=truth.shape)
    x[70:72, J["R_HAND"]] += (offset, 0.0, 0.0)
    outs = run(SkeletonFilter(SkeletonFilterConfig(lag=4)), x)
    flagged = [o.tag for o in outs if o.flags & FLAG_OUTLIER]
    assert flagged == [70, 71]
    y = np.array([o.positions for o in outs])
    assert np.linalg.norm(y[70:72, J["R_HAND"]] - truth[70:72, J["R_HAND"]], axis=1).max() < 0.04
