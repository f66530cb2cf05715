"""Runs the `onnx` package's full checker (with shape inference) on each file given; prints one
line per file with its opset, inputs and outputs, and fails on the first invalid one."""
import sys

import onnx

for path in sys.argv[1:]:
    model = onnx.load(path)
    onnx.checker.check_model(model, full_check=True)
    ins = [i.name for i in model.graph.input]
    outs = [o.name for o in model.graph.output]
    opset = {o.domain or "ai.onnx": o.version for o in model.opset_import}
    meta = {p.key: p.value for p in model.metadata_props}
    print(f"ok {path} opset={opset} inputs={ins} outputs={outs} variant={meta.get('smoke_seg.variant')}")
