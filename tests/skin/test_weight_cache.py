import numpy as np

from nodes.skin.weight_cache import load_weights, save_weights, weights_key


def test_key_changes_with_any_input_and_a_stale_file_is_not_used(tmp_path):
    V = np.zeros((4, 3))
    F = np.array([[0, 1, 2]])
    k = weights_key(V, F, "heat", (3.0,))
    assert k == weights_key(V.copy(), F.copy(), "heat", (3.0,))
    moved = V.copy()
    moved[0, 0] = 1e-9
    assert len({k, weights_key(moved, F, "heat", (3.0,)), weights_key(V, F, "artist", (3.0,)),
                weights_key(V, F, "heat", (4.0,)), weights_key(V, F.astype(np.int32), "heat", (3.0,))}) == 5

    idx = np.zeros((4, 4), np.int32)
    w = np.tile(np.float32([1, 0, 0, 0]), (4, 1))
    path = save_weights(tmp_path / "weights.heat.npz", k, indices=idx, weights=w, dense=np.ones((4, 2)))
    got = load_weights(path, k)
    np.testing.assert_array_equal(got["weights"], w)
    assert load_weights(path, weights_key(moved, F, "heat", (3.0,))) is None
    assert load_weights(tmp_path / "missing.npz", k) is None
    (tmp_path / "broken.npz").write_bytes(b"not a zip")
    assert load_weights(tmp_path / "broken.npz", k) is None
    assert list(tmp_path.glob("*.tmp*")) == []
