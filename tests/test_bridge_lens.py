"""The bridge's lens section: a clip's tracking camera (attribute names, y-up principal point)
<-> core.Distortion and core pixels, without Blender."""

from types import SimpleNamespace

import numpy as np
import pytest
from addon import module

import core


@pytest.fixture(scope="module")
def bridge():
    return module("bridge")


def test_coefficient_names_follow_cores_order(bridge):
    assert set(bridge.CLIP_COEFFICIENTS) == set(core.MODELS)
    for model, names in bridge.CLIP_COEFFICIENTS.items():
        assert len(names) == len(core.MODELS[model])
        # Blender's names end in core's: k1 .. k4, p1, p2
        assert all(n.endswith(c) for n, c in zip(names, core.MODELS[model], strict=True))
    assert bridge.CLIP_COEFFICIENTS["DIVISION"] == ("division_k1", "division_k2")
    assert bridge.CLIP_COEFFICIENTS["POLYNOMIAL"] == ("k1", "k2", "k3")


@pytest.mark.parametrize("model", list(core.MODELS))
def test_clip_values_round_trip(bridge, model):
    names = bridge.CLIP_COEFFICIENTS[model]
    values = {n: 0.01 * (i + 1) * (-1) ** i for i, n in enumerate(names)}
    values["k1"] = 99.0 if model != "POLYNOMIAL" else values["k1"]  # another model's attribute is not read
    d = bridge.clip_camera_to_distortion(model, values, (1920, 1080))
    assert d.model == model and d.image_size == (1920.0, 1080.0)
    assert d.coefficients == tuple(values[n] for n in names)
    back = bridge.distortion_to_clip_values(d)
    assert back.pop("distortion_model") == model
    assert back == {n: values[n] for n in names}
    # the tracking camera itself (attributes, not a mapping) reads the same
    cam = SimpleNamespace(**values)
    assert bridge.clip_camera_to_distortion(model, cam, (1920, 1080)) == d


def test_an_unknown_model_is_refused(bridge):
    with pytest.raises(ValueError, match="FISHEYE"):
        bridge.clip_camera_to_distortion("FISHEYE", {}, (10, 10))


def test_principal_point_between_the_clip_and_core(bridge):
    size = (1920, 1080)
    # Blender's default, the image centre, is the centre in core too
    assert bridge.clip_principal_point_to_core((960.0, 540.0), size) == (960.0, 540.0)
    # 100 px above the bottom edge is 100 px above core's bottom edge: y = 1080 - 100
    assert bridge.clip_principal_point_to_core((1000.0, 100.0), size) == (1000.0, 980.0)
    for pp in [(0.0, 0.0), (12.5, 1079.5), (1333.3, 222.2)]:
        there = bridge.clip_principal_point_to_core(pp, size)
        assert np.allclose(bridge.core_principal_point_to_clip(there, size), pp, rtol=0, atol=1e-12)
    # portrait: the height is the one reflected about
    assert bridge.clip_principal_point_to_core((300.0, 1500.0), (1080, 1920)) == (300.0, 420.0)
