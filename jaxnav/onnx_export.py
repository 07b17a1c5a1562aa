"""``policy.npz`` + ``policy.json`` -> ``policy.onnx`` (``pip install 'jaxnav[onnx]'``).

The graph takes ``obs`` (batch, obs_dim) float32 with a dynamic batch dimension and
returns ``action``: (batch, 2) float32 in [-1, 1], or (batch,) int64 for discrete
policies. It reads only the exported files (no JAX), so any exported policy converts:

    python -m jaxnav.onnx_export policy=runs/.../policy.npz [out=policy.onnx]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxnav.deploy.policy import HEADS, load_policy


def to_onnx(policy_path: str | Path, out: str | Path | None = None, opset: int = 17) -> Path:
    """Write the ONNX graph of an exported MLP policy; returns its path."""
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        raise ImportError("ONNX export needs onnx: pip install 'jaxnav[onnx]'") from None
    policy = load_policy(policy_path)
    meta, w = policy.meta, policy.w
    net = meta["network"]
    if net["lidar_encoder"] != "mlp":
        raise ValueError("ONNX export supports the MLP encoder (network.lidar_encoder=mlp)")
    clip = meta["observation"]["normalization"]
    inits, nodes = [], []

    def const(name, value):
        inits.append(numpy_helper.from_array(np.asarray(value, np.float32), name))
        return name

    const("mean", w["obs_mean"])
    const("std", np.sqrt(w["obs_var"] + clip["eps"]))
    const("lo", np.float32(-clip["clip"]))
    const("hi", np.float32(clip["clip"]))
    nodes += [
        helper.make_node("Sub", ["obs", "mean"], ["centred"]),
        helper.make_node("Div", ["centred", "std"], ["scaled"]),
        helper.make_node("Clip", ["scaled", "lo", "hi"], ["h0"]),
    ]
    x = "h0"
    # format-2 weight names: load_policy renames those of format-1 files
    layers = [f"encoder/hidden_{i}" for i in range(len(net["hidden"]))] + [HEADS[net["policy"]]]
    for i, layer in enumerate(layers):
        k = const(f"{layer}/kernel", w[f"actor/{layer}/kernel"])
        b = const(f"{layer}/bias", w[f"actor/{layer}/bias"])
        y = f"z{i}"
        nodes.append(helper.make_node("Gemm", [x, k, b], [y]))
        if i < len(layers) - 1:
            act = net["activation"]
            h = f"h{i + 1}"
            if act == "tanh":
                nodes.append(helper.make_node("Tanh", [y], [h]))
            elif act == "relu":
                nodes.append(helper.make_node("Relu", [y], [h]))
            elif act == "elu":
                nodes.append(helper.make_node("Elu", [y], [h], alpha=1.0))
            else:  # silu: x * sigmoid(x)
                nodes += [
                    helper.make_node("Sigmoid", [y], [f"s{i}"]),
                    helper.make_node("Mul", [y, f"s{i}"], [h]),
                ]
            y = h
        x = y
    kind = net["policy"]
    if kind == "categorical":
        nodes.append(helper.make_node("ArgMax", [x], ["action"], axis=1, keepdims=0))
        out_info = helper.make_tensor_value_info("action", TensorProto.INT64, ["batch"])
    else:
        if kind in ("tanh_gaussian", "deterministic_tanh"):
            nodes.append(helper.make_node("Tanh", [x], ["action"]))
        elif kind == "gaussian":
            const("amin", np.float32(-1.0))
            const("amax", np.float32(1.0))
            nodes.append(helper.make_node("Clip", [x, "amin", "amax"], ["action"]))
        else:  # load_policy admits no other head; a new one must be written here
            raise ValueError(f"no ONNX graph for the policy head {kind!r}")
        out_info = helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 2])
    graph = helper.make_graph(
        nodes,
        "jaxnav_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", policy.obs_dim])],
        [out_info],
        initializer=inits,
    )
    model = helper.make_model(
        graph, opset_imports=[helper.make_opsetid("", opset)], producer_name="jaxnav"
    )
    onnx.checker.check_model(model)
    out = Path(out) if out else Path(policy_path).with_suffix(".onnx")
    onnx.save(model, str(out))
    return out


def main(argv: list[str]) -> int:
    from jaxnav.cli import split_args
    from jaxnav.config import ConfigError

    opts, rest = split_args(argv, {"policy": "", "out": ""})
    if rest or not opts["policy"]:
        raise ConfigError("policy", "usage: python -m jaxnav.onnx_export policy=PATH.npz [out=F]")
    print(f"wrote {to_onnx(opts['policy'], opts['out'] or None)}")
    return 0


if __name__ == "__main__":
    from jaxnav.cli import run_main

    run_main(main)
