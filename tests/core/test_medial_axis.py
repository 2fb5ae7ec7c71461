import numpy as np

from scanrig.rigging.medial_axis import (
    arclength,
    closest_point_on_polyline,
    point_at_arclength,
    point_at_height,
)


def test_closest_point_on_an_L_shaped_polyline():
    poly = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]])
    q, s = closest_point_on_polyline(poly, np.array([0.5, 0.3, 0.0]))
    np.testing.assert_allclose(q, [0.5, 0, 0])
    assert s == 0.5
    q, s = closest_point_on_polyline(poly, np.array([2.0, 0.75, 0.0]))
    np.testing.assert_allclose(q, [1, 0.75, 0])
    assert abs(s - 1.75) < 1e-12


def test_point_at_height_and_arclength():
    poly = np.array([[0.0, 0, 0], [0, 2, 0], [1, 2, 0]])
    np.testing.assert_allclose(point_at_height(poly[:2], 0.5), [0, 0.5, 0])
    np.testing.assert_allclose(point_at_arclength(poly, 2.5), [0.5, 2, 0])
    assert arclength(poly) == 3.0
