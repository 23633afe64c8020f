"""A trained actor for other runtimes: `to_onnx` (the actor as an ONNX graph and its JSON contract)
and `check` (the ONNX file's commands against JAX's under onnxruntime, its inference time)."""
