"""Mirrored training faces: flipping twice is the identity; a frontal face's mirror is itself, renumbered."""

import numpy as np
import pytest

import aam
from aam.mirroring import IBUG68_MIRROR, mirror, mirror_permutation


def test_mirroring_twice_gives_back_the_face(train):
    image, points = train[0]
    once = mirror(image, points)
    twice = mirror(*once)
    np.testing.assert_array_equal(twice[0], image)
    np.testing.assert_array_equal(twice[1], points)
    assert not np.array_equal(once[0], image)


def test_the_ibug_permutation_maps_a_frontal_face_onto_itself():
    """A synthetic face with no turn: its mirror image, renumbered, lies where the face's own points do
    (up to the identity's small asymmetries); numbered as they were, the left and right sides cross."""
    pose = aam.synthetic.Pose(angle=0.0, scale=100.0, tx=128.0, ty=128.0)
    points = aam.synthetic.face_shape(aam.synthetic.Identity(), aam.synthetic.Expression(), pose)
    image = np.zeros((256, 256), np.uint8)
    _, mirrored = mirror(image, points)
    # reflect about the face's own vertical axis rather than the image's
    axis = points[[27, 28, 29, 30, 33, 51, 57, 62, 66, 8], 0].mean()
    mirrored[:, 0] += 2 * axis - 255
    size = aam.evaluation.face_size(points)
    assert np.abs(mirrored - points).max() < 0.01 * size
    _, unpermuted = mirror(image, points, permutation=range(68))
    unpermuted[:, 0] += 2 * axis - 255
    assert np.abs(unpermuted - points).max() > 0.3 * size


def test_permutations_are_checked():
    assert mirror_permutation(68) is not None and len(IBUG68_MIRROR) == 68
    with pytest.raises(aam.ParameterError, match="58-point"):
        mirror_permutation(58)
    with pytest.raises(aam.ParameterError, match="permutation of 0 .. 3"):
        mirror_permutation(4, (0, 1, 2, 2))
    with pytest.raises(aam.ParameterError, match="own inverse"):
        mirror_permutation(3, (1, 2, 0))
    assert mirror_permutation(3, (2, 1, 0)).tolist() == [2, 1, 0]
