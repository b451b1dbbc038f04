"""Writing `policy.onnx`: the actor (observation normaliser inside) plus the deploy contract."""

from __future__ import annotations

import threading
import warnings
from pathlib import Path

import torch

from .metadata import deploy_metadata, write_metadata

# torch.onnx.export keeps process-wide state (it refuses to start while another export runs): two labs in one
# process export in turn.
EXPORT_LOCK = threading.RLock()


def without_hooks(module: torch.nn.Module) -> torch.nn.Module:
    """Strip the hooks that rsl_rl's `as_onnx` deep copy carried over from the live actor.

    The lab's hooks apply queued page changes as each layer runs (a save, a checkpoint switch). Left on the
    copy, they ran that work inside the tracer: a save applied there fails the export, and in the soak test
    the tracer segfaulted on a cleared tracing state (`TracingState::getOutput`, in a core dump) until the
    hooks were stripped. The latent tap's hook would record the dummy input as a latent. The exported graph
    is the layers alone.
    """
    for m in module.modules():
        for hooks in (m._forward_pre_hooks, m._forward_hooks, m._backward_pre_hooks, m._backward_hooks):
            hooks.clear()
    return module


def export_onnx(
    actor, env, path: Path, method: str, checkpoint: str, iteration: int, kind: str = "mlp"
) -> Path:
    """Trace rsl_rl's deterministic ONNX form of `actor` (any policy family trained in `env`; `kind` names it)
    and add its contract. A memory policy's state is explicit: inputs after `obs`, outputs after `actions`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    module = without_hooks(actor.as_onnx(verbose=False).to("cpu").eval())
    tmp = path.with_suffix(".onnx.part")
    with EXPORT_LOCK, warnings.catch_warnings():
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
    meta = deploy_metadata(env, method, checkpoint, iteration)
    dummy = module.get_dummy_inputs()
    meta["policy"]["kind"] = kind
    meta["policy"]["input"]["shape"] = list(dummy[0].shape)
    meta["policy"]["state"] = [
        {"name": name, "shape": list(x.shape), "output": out, "reset": "zeros"}
        for name, out, x in zip(module.input_names[1:], module.output_names[1:], dummy[1:], strict=True)
    ]
    write_metadata(tmp, meta)
    tmp.replace(path)
    return path
