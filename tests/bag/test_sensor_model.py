"""The sensor model against the real sensor it imitates, and its labels against what it did."""

from __future__ import annotations

import numpy as np
import pytest

from messages.joint_sets import J, NITE15_BONES, NITE15_MIRROR
from nodes.bag import sensor_model as sm
from nodes.bag.datasets import read_cad60

STILL = "0512172825.txt"


@pytest.fixture(scope="module")
def still(shared_data):
    return read_cad60(shared_data / "kinect" / "CAD60" / STILL).positions.astype(np.float64)


def standing_truth(T: int) -> np.ndarray:
    """A fixed, plausible standing pose (metres, camera frame), repeated T times."""
    pose = np.zeros((15, 3))
    for name, (x, y) in {"HEAD": (0, 0.65), "NECK": (0, 0.45), "L_SHOULDER": (-0.18, 0.43),
                         "R_SHOULDER": (0.18, 0.43), "L_ELBOW": (-0.22, 0.15), "R_ELBOW": (0.22, 0.15),
                         "L_HAND": (-0.25, -0.1), "R_HAND": (0.25, -0.1), "TORSO": (0, 0.2),
                         "L_HIP": (-0.1, -0.05), "R_HIP": (0.1, -0.05), "L_KNEE": (-0.1, -0.5),
                         "R_KNEE": (0.1, -0.5), "L_FOOT": (-0.1, -0.92), "R_FOOT": (0.1, -0.92)}.items():
        pose[J[name]] = [x, y, 2.5]
    return np.repeat(pose[None], T, axis=0)


def test_fitted_constants_are_what_the_fit_finds_on_the_still_take(still):
    sigma, rho = sm.fit_jitter(still)
    np.testing.assert_allclose(sm.JITTER_SIGMA_M, sigma, atol=0.06e-3)
    np.testing.assert_allclose(sm.JITTER_RHO, rho, atol=0.006)


def test_simulated_still_jitter_matches_the_real_sensor(still):
    real = np.linalg.norm(np.diff(still, axis=0), axis=2)
    truth = np.repeat(np.median(still, axis=0)[None], 9000, axis=0)
    sim = sm.simulate(truth, 30.0, seed=1, wrong_frame_rate=0.0, bone_wobble=0.0)
    fake = np.linalg.norm(np.diff(sim.positions.astype(np.float64), axis=0), axis=2)
    med = np.median(fake, axis=0) / np.median(real, axis=0)
    p99 = np.percentile(fake, 99, axis=0) / np.percentile(real, 99, axis=0)
    assert np.all((med > 0.75) & (med < 1.25)), med
    assert np.all((p99 > 0.65) & (p99 < 1.35)), p99
    # whole-body figures of the data README: median 2-3.5 mm, p99 about 10 mm
    assert 0.002 <= np.median(fake) <= 0.0035 and 0.006 <= np.percentile(fake, 99) <= 0.014


def test_seeded_and_reproducible():
    truth = standing_truth(600)
    a, b = sm.simulate(truth, 30, seed=5), sm.simulate(truth, 30, seed=5)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.kinds == b.kinds
    c = sm.simulate(truth, 30, seed=6)
    assert not np.array_equal(a.positions, c.positions)


def test_wrong_frame_rate_kinds_and_bursts():
    truth = standing_truth(30000)
    sim = sm.simulate(truth, 30, seed=2, wrong_frame_rate=0.05, kinds=("swap", "garbage"), max_burst=3)
    wrong = sim.wrong
    assert 0.04 < wrong.mean() < 0.06
    assert set(sim.kinds) == {"ok", "swap", "garbage"}
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, wrong.astype(int), 0])))[::2]
    assert runs.max() <= 6 and 1.5 < runs.mean() < 2.5   # bursts of 1-3 (adjacent bursts may touch)
    none = sm.simulate(truth, 30, seed=2, wrong_frame_rate=0.0)
    assert not none.wrong.any()


def test_labels_describe_what_was_done():
    truth = standing_truth(6000)
    sim = sm.simulate(truth, 30, seed=4, wrong_frame_rate=0.1)
    clean = sim.clean
    seen = {"swap": 0, "snap": 0, "garbage": 0}
    for t, (kind, joints) in enumerate(zip(sim.kinds, sim.joints)):
        P = sim.positions[t]
        untouched = np.setdiff1d(np.arange(15), joints)
        np.testing.assert_array_equal(P[untouched], clean[t, untouched])
        if kind == "ok":
            assert len(joints) == 0
            np.testing.assert_array_equal(P, clean[t])
            continue
        seen[kind] += 1
        if kind == "swap":   # the labelled joints hold their mirror partners' positions
            np.testing.assert_array_equal(P[joints], clean[t, [NITE15_MIRROR[j] for j in joints]])
        elif kind == "snap":  # a limb rotated about its root: lengths kept, position moved
            root = {J["L_ELBOW"]: J["L_SHOULDER"], J["R_ELBOW"]: J["R_SHOULDER"],
                    J["L_KNEE"]: J["L_HIP"], J["R_KNEE"]: J["R_HIP"]}[joints.min()]
            mid, end = sorted(joints)
            for a, b in ((root, mid), (mid, end)):
                assert np.linalg.norm(P[b] - P[a]) == pytest.approx(np.linalg.norm(clean[t, b] - clean[t, a]), abs=1e-5)
            assert np.linalg.norm(P[end] - clean[t, end]) > 0.1
        else:
            assert len(joints) == 15 and (sim.confidence[t] == 0).sum() == 8
    assert all(v > 20 for v in seen.values()), seen


def test_bone_wobble_matches_the_kinect_sdk_level():
    truth = standing_truth(30000)
    sim = sm.simulate(truth, 30, seed=3, wrong_frame_rate=0.0, jitter=0.0)
    lengths = np.stack([np.linalg.norm(sim.positions[:, c] - sim.positions[:, p], axis=1) for p, c in NITE15_BONES], 1)
    ratio = lengths.std(axis=0) / sm.BONE_STD_M
    assert np.all((ratio > 0.7) & (ratio < 1.3)), ratio
    lag = int(round(sm.BONE_TAU_S * 30))   # correlation falls to 1/e after tau
    r = lengths - lengths.mean(axis=0)
    corr = (r[lag:] * r[:-lag]).sum(axis=0) / (r ** 2).sum(axis=0)
    assert np.all(np.abs(corr - np.exp(-1)) < 0.15), corr
    fixed = sm.simulate(truth, 30, seed=3, wrong_frame_rate=0.0, jitter=0.0, bone_wobble=0.0)
    np.testing.assert_allclose(fixed.positions, truth, atol=1e-6)


def test_bad_arguments():
    with pytest.raises(ValueError, match="shape"):
        sm.simulate(np.zeros((10, 14, 3)), 30)
    with pytest.raises(ValueError, match="kinds"):
        sm.simulate(standing_truth(10), 30, kinds=("teleport",))
    with pytest.raises(ValueError, match="wrong_frame_rate"):
        sm.simulate(standing_truth(10), 30, wrong_frame_rate=1.5)
