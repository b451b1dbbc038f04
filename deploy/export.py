"""Writing `policy.onnx`: the actor (observation normaliser inside) plus the deploy contract."""

from __future__ import annotations

import warnings
from pathlib import Path

import torch

from .metadata import deploy_metadata, write_metadata


def export_onnx(actor, env, path: Path, method: str, checkpoint: str, iteration: int) -> Path:
    """Trace rsl_rl's deterministic ONNX form of `actor` (an MLPModel trained in `env`) and add its contract."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    module = actor.as_onnx(verbose=False).to("cpu").eval()
    tmp = path.with_suffix(".onnx.part")
    with warnings.catch_warnings():
        # the TorchScript exporter takes ~1 s where torch.export's takes ~4 s and prints a page
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            module.get_dummy_inputs(),
            str(tmp),
            export_params=True,
            opset_version=18,
            input_names=module.input_names,
            output_names=module.output_names,
            dynamo=False,
        )
    write_metadata(tmp, deploy_metadata(env, method, checkpoint, iteration))
    tmp.replace(path)
    return path
