"""The binding's errors, straight through photonbake.Scene / add_mesh (as the add-on meets them)."""
import numpy as np
import photonbake
import pytest

P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
I = np.array([[0, 1, 2]], np.uint32)


def test_nan_positions_raise_value_error_naming_the_mesh():
    s = photonbake.Scene()
    bad = P.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"mesh 'Broken'.*positions.*non-finite"):
        s.add_mesh("Broken", bad, I)


def test_bad_indices_raise_value_error():
    s = photonbake.Scene()
    with pytest.raises(ValueError, match=r"mesh 'Tri'.*indices.*vertex 3"):
        s.add_mesh("Tri", P, np.array([[0, 1, 3]], np.uint32))
    with pytest.raises(ValueError, match=r"indices"):
        s.add_mesh("Neg", P, np.array([[0, -1, 2]], np.int64))
    with pytest.raises(ValueError, match=r"indices"):
        s.add_mesh("Shape", P, np.array([0, 1, 2], np.uint32))


def test_zero_resolution_raises_value_error():
    s = photonbake.Scene()
    with pytest.raises(ValueError, match=r"mesh 'Tri'.*resolution 0"):
        s.add_mesh("Tri", P, I, resolution=0)


def test_a_valid_mesh_is_accepted_after_the_errors():
    s = photonbake.Scene()
    for bad in (dict(resolution=0), dict(indices=np.array([[0, 1, 9]], np.uint32))):
        kw = dict(name="Tri", positions=P, indices=I)
        kw.update(bad)
        with pytest.raises(ValueError):
            s.add_mesh(**kw)
    s.add_mesh("Tri", P, I)
    assert s.mesh_count == 1
