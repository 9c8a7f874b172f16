"""The contract in numpy: skeleton, features, recovery. Imports neither torch nor onnxruntime."""
