"""The ONNX pose backend's contract, with tiny models built in the test (no weights shipped)."""

from __future__ import annotations

import numpy as np
import pytest
from onnx import TensorProto, helper, numpy_helper, save

from rpgkit.errors import RpgkitError
from rpgkit.video import make_backend
from rpgkit.video.synthetic import landmarks_from_smpl_joints


def _model(path, image_xy, world, nchw=False, outputs=("image_landmarks", "world_landmarks", "score")):
    shape = [1, 3, 64, 96] if nchw else [1, 64, 96, 3]
    nodes = [helper.make_node("Constant", [], ["image_landmarks"],
                              value=numpy_helper.from_array(image_xy.astype(np.float32)[None], "a")),
             helper.make_node("Constant", [], ["world_landmarks"],
                              value=numpy_helper.from_array(world.astype(np.float32)[None], "b")),
             helper.make_node("ReduceMean", ["image"], ["score"], keepdims=0)]  # presence = brightness
    outs = [helper.make_tensor_value_info(n, TensorProto.FLOAT, None) for n in outputs]
    graph = helper.make_graph([n for n in nodes if n.output[0] in outputs], "pose",
                              [helper.make_tensor_value_info("image", TensorProto.FLOAT, shape)], outs)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    save(model, str(path))
    return path


def _landmarks():
    from rpgkit.human import smpl

    world = landmarks_from_smpl_joints(smpl.rest_joints(smpl.builtin_offsets(1.7))[None])[0]
    world = world[:, [0, 2, 1]] * [1.0, -1.0, 1.0]  # z-up rest -> camera axes (y down)
    image = np.clip(0.5 + world[:, :2] / 2.5, 0.0, 1.0)  # somewhere inside the model input
    return image, world


@pytest.mark.parametrize("nchw", [False, True])
def test_onnx_backend_maps_model_coordinates_back_to_the_frame(tmp_path, nchw):
    image, world = _landmarks()
    est = make_backend("onnx", model=_model(tmp_path / "m.onnx", image, world, nchw))
    frame = np.full((360, 640, 3), 200, np.uint8)  # 16:9 into a 3:2 input: letterboxed top and bottom
    lm = est(frame)
    assert lm is not None
    s = 96 / 640  # scale of the letterbox; the padding is vertical: (64 - 360 s) / 2
    pad_y = (64 - round(360 * s)) // 2
    np.testing.assert_allclose(lm.image_xy[:, 0], image[:, 0] * 96 / s, rtol=1e-4)
    np.testing.assert_allclose(lm.image_xy[:, 1], (image[:, 1] * 64 - pad_y) / s, rtol=1e-4)
    np.testing.assert_allclose(lm.world_xyz, world, atol=1e-6)
    assert np.all(lm.visibility == 1.0)
    assert est(np.zeros((360, 640, 3), np.uint8)) is None  # score 0: nobody


def test_onnx_backend_errors_name_the_problem(tmp_path):
    image, world = _landmarks()
    with pytest.raises(RpgkitError, match="needs a model file"):
        make_backend("onnx")
    with pytest.raises(RpgkitError, match="no such ONNX model"):
        make_backend("onnx", model=tmp_path / "missing.onnx")
    bad = _model(tmp_path / "bad.onnx", image, world, outputs=("image_landmarks", "score"))
    with pytest.raises(RpgkitError, match=r"lack \['world_landmarks'\]"):
        make_backend("onnx", model=bad)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(RpgkitError, match="cannot load"):
        make_backend("onnx", model=junk)
