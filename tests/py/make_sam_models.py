"""Writes small ONNX models with Segment Anything's export signature, for testing the sam teacher.

    python make_sam_models.py OUT_DIR

OUT_DIR/encoder.onnx: input `image` [1,3,1024,1024] -> `image_embeddings` [1,256,64,64]
(16x16 average pooling, then a 1x1 convolution to 256 channels).

OUT_DIR/decoder.onnx: segment-anything's prompt decoder inputs (image_embeddings, point_coords,
point_labels, mask_input, has_mask_input, orig_im_size) -> masks [1,1,H,W], iou_predictions
[1,1], low_res_masks [1,1,256,256]. Its mask is the prompt box (points 0 and 1, mapped back from
the 1024 frame to the original size) grown by half its width and height on each side, as logits
+10 inside / -10 outside, so a test can check prompts, clipping and union exactly. The embedding
enters with weight zero (the graph must still consume it).

OUT_DIR/wrong_encoder.onnx: an encoder with another signature (input `input` [1,3,512,512]).
"""

import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper


def const(name, value, dtype=np.float32):
    return numpy_helper.from_array(np.asarray(value, dtype=dtype), name)


def encoder(path, in_name="image", side=1024):
    nodes = [
        helper.make_node("AveragePool", ["x"], ["pooled"], kernel_shape=[16, 16], strides=[16, 16]),
        helper.make_node("Conv", ["pooled", "w"], ["image_embeddings"]),
    ]
    nodes[0].input[0] = in_name
    inits = [const("w", np.full((256, 3, 1, 1), 1.0 / 3.0))]
    g = helper.make_graph(
        nodes,
        "sam_encoder_test",
        [helper.make_tensor_value_info(in_name, TensorProto.FLOAT, [1, 3, side, side])],
        [helper.make_tensor_value_info("image_embeddings", TensorProto.FLOAT, [1, 256, side // 16, side // 16])],
        inits,
    )
    save(g, path)


def decoder(path):
    n = helper.make_node
    nodes = [
        # scale from the 1024 frame back to the original: max(H, W) / 1024
        n("ReduceMax", ["orig_im_size"], ["longest"], keepdims=0),
        n("Div", ["longest", "c1024"], ["scale"]),
        n("Mul", ["point_coords", "scale"], ["pts"]),  # [1, N, 2]
        n("Gather", ["pts", "i0"], ["p0"], axis=1),  # [1, 2] (x0, y0)
        n("Gather", ["pts", "i1"], ["p1"], axis=1),  # [1, 2] (x1, y1)
        n("Sub", ["p1", "p0"], ["size"]),
        n("Mul", ["size", "half"], ["grow"]),
        n("Sub", ["p0", "grow"], ["lo"]),
        n("Add", ["p1", "grow"], ["hi"]),
        n("Gather", ["lo", "i0"], ["lo_x"], axis=1),
        n("Gather", ["lo", "i1"], ["lo_y"], axis=1),
        n("Gather", ["hi", "i0"], ["hi_x"], axis=1),
        n("Gather", ["hi", "i1"], ["hi_y"], axis=1),
        # pixel centres 0.5, 1.5, ... along each axis
        n("Cast", ["orig_im_size"], ["size_i"], to=TensorProto.INT64),
        n("Gather", ["size_i", "i0"], ["h"], axis=0),
        n("Gather", ["size_i", "i1"], ["w"], axis=0),
        n("Range", ["zero_i", "h", "one_i"], ["ys_i"]),
        n("Range", ["zero_i", "w", "one_i"], ["xs_i"]),
        n("Cast", ["ys_i"], ["ys0"], to=TensorProto.FLOAT),
        n("Cast", ["xs_i"], ["xs0"], to=TensorProto.FLOAT),
        n("Add", ["ys0", "half"], ["ys"]),
        n("Add", ["xs0", "half"], ["xs"]),
        n("GreaterOrEqual", ["xs", "lo_x"], ["x_ge"]),
        n("Less", ["xs", "hi_x"], ["x_lt"]),
        n("And", ["x_ge", "x_lt"], ["x_in_b"]),
        n("GreaterOrEqual", ["ys", "lo_y"], ["y_ge"]),
        n("Less", ["ys", "hi_y"], ["y_lt"]),
        n("And", ["y_ge", "y_lt"], ["y_in_b"]),
        n("Cast", ["x_in_b"], ["x_in"], to=TensorProto.FLOAT),
        n("Cast", ["y_in_b"], ["y_in"], to=TensorProto.FLOAT),
        n("Unsqueeze", ["y_in", "ax1"], ["y_col"]),  # [H, 1]
        n("Unsqueeze", ["x_in", "ax0"], ["x_row"]),  # [1, W]
        n("Mul", ["y_col", "x_row"], ["inside"]),  # [H, W]
        n("Mul", ["inside", "c20"], ["scaled"]),
        n("Sub", ["scaled", "c10"], ["logits_hw"]),
        # the embedding, prompt labels and mask input enter with weight zero
        n("ReduceMean", ["image_embeddings"], ["emb_mean"], keepdims=0),
        n("ReduceMean", ["point_labels"], ["lab_mean"], keepdims=0),
        n("ReduceMean", ["mask_input"], ["mask_mean"], keepdims=0),
        n("ReduceMean", ["has_mask_input"], ["has_mean"], keepdims=0),
        n("Add", ["emb_mean", "lab_mean"], ["s1"]),
        n("Add", ["s1", "mask_mean"], ["s2"]),
        n("Add", ["s2", "has_mean"], ["s3"]),
        n("Mul", ["s3", "c0"], ["nothing"]),
        n("Add", ["logits_hw", "nothing"], ["logits"]),
        n("Unsqueeze", ["logits", "ax01"], ["masks"]),
        n("Add", ["iou_c", "nothing"], ["iou_predictions"]),
        n("Add", ["low_c", "nothing"], ["low_res_masks"]),
    ]
    inits = [
        const("c1024", 1024.0),
        const("half", 0.5),
        const("c20", 20.0),
        const("c10", 10.0),
        const("c0", 0.0),
        const("i0", 0, np.int64),
        const("i1", 1, np.int64),
        const("zero_i", 0, np.int64),
        const("one_i", 1, np.int64),
        const("ax0", [0], np.int64),
        const("ax1", [1], np.int64),
        const("ax01", [0, 1], np.int64),
        const("iou_c", [[0.9]]),
        const("low_c", np.zeros((1, 1, 256, 256))),
    ]
    f = TensorProto.FLOAT
    inputs = [
        helper.make_tensor_value_info("image_embeddings", f, [1, 256, 64, 64]),
        helper.make_tensor_value_info("point_coords", f, [1, "num_points", 2]),
        helper.make_tensor_value_info("point_labels", f, [1, "num_points"]),
        helper.make_tensor_value_info("mask_input", f, [1, 1, 256, 256]),
        helper.make_tensor_value_info("has_mask_input", f, [1]),
        helper.make_tensor_value_info("orig_im_size", f, [2]),
    ]
    outputs = [
        helper.make_tensor_value_info("masks", f, [1, 1, "h", "w"]),
        helper.make_tensor_value_info("iou_predictions", f, [1, 1]),
        helper.make_tensor_value_info("low_res_masks", f, [1, 1, 256, 256]),
    ]
    save(helper.make_graph(nodes, "sam_decoder_test", inputs, outputs, inits), path)


def save(graph, path):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="smoke_seg tests")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    encoder(out / "encoder.onnx")
    decoder(out / "decoder.onnx")
    encoder(out / "wrong_encoder.onnx", in_name="input", side=512)
    print("wrote", out)


if __name__ == "__main__":
    main()
