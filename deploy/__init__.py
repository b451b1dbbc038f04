"""Deployment: the contract in `policy.onnx` (metadata.py), its export (export.py), and a plain-MuJoCo check
that runs the file with nothing but that contract and the model (sim2sim.py)."""
