"""``policy.npz`` + ``policy.json`` -> ``policy.onnx`` (``pip install 'jaxnav[onnx]'``).

The graph takes ``obs`` (batch, obs_dim) float32 with a dynamic batch dimension and
returns ``action``: (batch, 2) float32 in [-1, 1], or (batch,) int64 for discrete
policies. It reads only the exported files (no JAX), so any exported policy converts.
A policy with a set encoder of the neighbours (``network.neighbors``) takes any number
of neighbour slots: its ``obs`` has a dynamic second dimension too
(``slices.neighbors[0] + 6 K``, K >= 1). The graph takes the observation as built
(``jaxnav.deploy.ObservationBuilder``): a policy's ``observation.hide_beyond_goal`` is
part of building it, not of the graph.

    python -m jaxnav.onnx_export policy=runs/.../policy.npz [out=policy.onnx]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxnav.deploy.neighbors import NEIGHBOR_FEATURES
from jaxnav.deploy.policy import HEADS, load_policy


def _activation(act: str, x: str, out: str, helper) -> list:
    """Nodes computing ``out = act(x)``."""
    if act == "tanh":
        return [helper.make_node("Tanh", [x], [out])]
    if act == "relu":
        return [helper.make_node("Relu", [x], [out])]
    if act == "elu":
        return [helper.make_node("Elu", [x], [out], alpha=1.0)]
    # silu: x * sigmoid(x)
    return [
        helper.make_node("Sigmoid", [x], [f"{out}_sig"]),
        helper.make_node("Mul", [x, f"{out}_sig"], [out]),
    ]


def _neighbor_nodes(policy, slots: str, const, nodes: list, helper) -> str:
    """Append the set encoder of ``slots`` (batch, K, 6) to ``nodes`` (as
    :func:`jaxnav.deploy.neighbors.encode_neighbors` computes it); returns the name of
    its (batch, H) output."""
    w, act, kind = policy.w, policy.meta["network"]["activation"], policy._neighbors
    mk = helper.make_node
    p = "actor/encoder/neighbors"
    const("nb_flag", np.int64(NEIGHBOR_FEATURES - 1), np.int64)
    const("nb_half", np.float32(0.5))
    const("nb_unit", np.float32(1.0))
    const("ax1", [1], np.int64)
    const("ax2", [2], np.int64)
    nodes += [
        mk("Gather", [slots, "nb_flag"], ["nb_flagv"], axis=2),  # (B, K)
        mk("Greater", ["nb_flagv", "nb_half"], ["nb_valid"]),
        mk("Cast", ["nb_valid"], ["nb_m"], to=1),  # float
        mk("Unsqueeze", ["nb_m", "ax2"], ["nb_m3"]),  # (B, K, 1)
        mk("Unsqueeze", ["nb_valid", "ax2"], ["nb_valid3"]),
    ]
    e = slots
    for i in range(policy._nhidden):
        k = const(f"phi_{i}/kernel", w[f"{p}/phi_{i}/kernel"])
        b = const(f"phi_{i}/bias", w[f"{p}/phi_{i}/bias"])
        nodes += [mk("MatMul", [e, k], [f"phi{i}_mm"]), mk("Add", [f"phi{i}_mm", b], [f"phi{i}_z"])]
        nodes += _activation(act, f"phi{i}_z", f"phi{i}_h", helper)
        e = f"phi{i}_h"
    nodes += [
        mk("Mul", [e, "nb_m3"], ["nb_em"]),
        mk("ReduceSum", ["nb_em", "ax1"], ["nb_total"], keepdims=0),  # (B, H)
        mk("ReduceSum", ["nb_m3", "ax1"], ["nb_count_raw"], keepdims=0),  # (B, 1)
        mk("Max", ["nb_count_raw", "nb_unit"], ["nb_count"]),
    ]
    if kind == "deepsets":
        if policy._pool == "sum":
            return "nb_total"
        if policy._pool == "mean":
            nodes.append(mk("Div", ["nb_total", "nb_count"], ["nb_out"]))
            return "nb_out"
        const("nb_neg", np.float32(-1e9))
        const("nb_zero", np.float32(0.0))
        nodes += [
            mk("Where", ["nb_valid3", e, "nb_neg"], ["nb_masked"]),
            mk("ReduceMax", ["nb_masked"], ["nb_best"], axes=[1], keepdims=0),
            mk("Greater", ["nb_count_raw", "nb_zero"], ["nb_any"]),
            mk("Where", ["nb_any", "nb_best", "nb_zero"], ["nb_out"]),
        ]
        return "nb_out"
    # attention: the score layer on [e_i, mean] as e_i @ W_e + mean @ W_m (no broadcast)
    kernel = w[f"{p}/score_0/kernel"]
    h = kernel.shape[0] // 2
    const("nb_neg", np.float32(-1e9))
    const("nb_tiny", np.float32(1e-12))
    const("score_0/kernel_e", kernel[:h])
    const("score_0/kernel_m", kernel[h:])
    const("score_0/bias", w[f"{p}/score_0/bias"])
    const("score_out/kernel", w[f"{p}/score_out/kernel"])
    const("score_out/bias", w[f"{p}/score_out/bias"])
    nodes += [
        mk("Div", ["nb_total", "nb_count"], ["nb_mean"]),
        mk("MatMul", ["nb_mean", "score_0/kernel_m"], ["sc_m"]),
        mk("Unsqueeze", ["sc_m", "ax1"], ["sc_m3"]),  # (B, 1, S)
        mk("MatMul", [e, "score_0/kernel_e"], ["sc_e"]),
        mk("Add", ["sc_e", "sc_m3"], ["sc_em"]),
        mk("Add", ["sc_em", "score_0/bias"], ["sc_z"]),
    ]
    nodes += _activation(act, "sc_z", "sc_h", helper)
    nodes += [
        mk("MatMul", ["sc_h", "score_out/kernel"], ["sc_o"]),
        mk("Add", ["sc_o", "score_out/bias"], ["sc_o3"]),
        mk("Squeeze", ["sc_o3", "ax2"], ["sc_s"]),  # (B, K)
        mk("Where", ["nb_valid", "sc_s", "nb_neg"], ["sc_masked"]),
        mk("ReduceMax", ["sc_masked"], ["sc_top"], axes=[1], keepdims=1),
        mk("Sub", ["sc_masked", "sc_top"], ["sc_shift"]),
        mk("Exp", ["sc_shift"], ["sc_exp"]),
        mk("Mul", ["sc_exp", "nb_m"], ["sc_ex"]),
        mk("ReduceSum", ["sc_ex", "ax1"], ["sc_sum"], keepdims=1),
        mk("Max", ["sc_sum", "nb_tiny"], ["sc_den"]),
        mk("Div", ["sc_ex", "sc_den"], ["sc_w"]),
        mk("Unsqueeze", ["sc_w", "ax2"], ["sc_w3"]),
        mk("Mul", [e, "sc_w3"], ["sc_we"]),
        mk("ReduceSum", ["sc_we", "ax1"], ["nb_out"], keepdims=0),
    ]
    return "nb_out"


def to_onnx(policy_path: str | Path, out: str | Path | None = None, opset: int = 17) -> Path:
    """Write the ONNX graph of an exported MLP policy; returns its path. The graph is the
    network alone (``Policy.raw_action``): a policy.json ``goal_frame`` is applied around
    it by :func:`jaxnav.deploy.goal_frame.in_goal_frame` and a ``velocity_filter`` after
    it by :func:`jaxnav.deploy.velocity_filter.filter_velocity`, not in the graph."""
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

    def const(name, value, dtype=np.float32):
        inits.append(numpy_helper.from_array(np.asarray(value, dtype), name))
        return name

    d = policy.obs_dim
    start = policy._nstart if policy._set else d  # the normalized part of obs
    const("mean", w["obs_mean"][:start])
    const("std", np.sqrt(w["obs_var"][:start] + clip["eps"]))
    const("lo", np.float32(-clip["clip"]))
    const("hi", np.float32(clip["clip"]))
    rest = "obs"
    if policy._set:
        big = np.iinfo(np.int64).max
        const("i_start", [start], np.int64)
        const("i_zero", [0], np.int64)
        const("i_end", [big], np.int64)
        const("i_one", [1], np.int64)
        nodes += [
            helper.make_node("Slice", ["obs", "i_zero", "i_start", "i_one"], ["obs_rest"]),
            helper.make_node("Slice", ["obs", "i_start", "i_end", "i_one"], ["obs_nb"]),
        ]
        rest = "obs_rest"
    nodes += [
        helper.make_node("Sub", [rest, "mean"], ["centred"]),
        helper.make_node("Div", ["centred", "std"], ["scaled"]),
        helper.make_node("Clip", ["scaled", "lo", "hi"], ["h0"]),
    ]
    x = "h0"
    if policy._set:  # neighbour slots: identity normalizer, then the set encoder
        const("slot_shape", [0, -1, NEIGHBOR_FEATURES], np.int64)
        nodes += [
            helper.make_node("Clip", ["obs_nb", "lo", "hi"], ["nb_clipped"]),
            helper.make_node("Reshape", ["nb_clipped", "slot_shape"], ["slots"]),
        ]
        pooled = _neighbor_nodes(policy, "slots", const, nodes, helper)
        nodes.append(helper.make_node("Concat", ["h0", pooled], ["h0_all"], axis=1))
        x = "h0_all"
    # format-2 weight names: load_policy renames those of format-1 files
    layers = [f"encoder/hidden_{i}" for i in range(len(net["hidden"]))] + [HEADS[net["policy"]]]
    for i, layer in enumerate(layers):
        k = const(f"{layer}/kernel", w[f"actor/{layer}/kernel"])
        b = const(f"{layer}/bias", w[f"actor/{layer}/bias"])
        y = f"z{i}"
        nodes.append(helper.make_node("Gemm", [x, k, b], [y]))
        if i < len(layers) - 1:
            h = f"h{i + 1}"
            nodes += _activation(net["activation"], y, h, helper)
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
        elif kind == "gaussian_disc":  # mean / max(1, |mean|)
            const("one", np.float32(1.0))
            nodes.append(helper.make_node("ReduceL2", [x], ["mean_norm"], axes=[1], keepdims=1))
            nodes.append(helper.make_node("Max", ["mean_norm", "one"], ["mean_scale"]))
            nodes.append(helper.make_node("Div", [x, "mean_scale"], ["action"]))
        else:  # load_policy admits no other head; a new one must be written here
            raise ValueError(f"no ONNX graph for the policy head {kind!r}")
        out_info = helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 2])
    graph = helper.make_graph(
        nodes,
        "jaxnav_policy",
        [
            helper.make_tensor_value_info(
                "obs", TensorProto.FLOAT, ["batch", "obs_dim" if policy._set else d]
            )
        ],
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
