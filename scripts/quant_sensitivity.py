"""Which weights the tiny fixture's logits are sensitive to: the measurements behind the q4 policy of
weights_tools/storage_policy.h (docs/performance.md, "Accuracy on the tiny fixture").

Usage: /usr/bin/python3 scripts/quant_sensitivity.py [fixture_dir] [--trials N]

Weights are quantized and dequantized in numpy exactly as kernels/formats.cpp does (q8_0: max|x|/127;
q4_0: the element of largest magnitude maps to -8; f16 scales), then the fixture's forward pass runs in
f32 through scripts/demo_model/qwen3vl_torch.py, so these figures isolate the weight error (the runtime
adds int8 activations and an f16 KV cache on top). One quantization of one random model is a single
draw: `--trials` repeats each policy on weights perturbed by 1% first, which moves the rounding of many
elements, and reports the spread of 1 - cosine of the last position's logits against the golden ones.
The prompt positions' top-1 agreement (issue #6's q8 target: 98%) is printed as quantized; the last
line shows how little it takes to move it: f32 weights perturbed by 0.1%, a fifth of q8_0's error.
"""

import argparse
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "demo_model"))
from check_fixture import DEFAULT_FIXTURE, load_model  # noqa: E402


def blocks_of_32(w):
    n, k = w.shape
    padded = np.zeros((n, (k + 31) // 32 * 32), np.float32)
    padded[:, :k] = w
    return padded.reshape(n, -1, 32), k


def f16(x):
    return x.astype(np.float16).astype(np.float32)


def q8_0(w):
    b, k = blocks_of_32(w)
    d = f16(np.abs(b).max(-1, keepdims=True) / 127)
    q = np.clip(np.rint(b / np.where(d == 0, 1, d)), -127, 127)
    return (q * d).reshape(w.shape[0], -1)[:, :k]


def q4_0(w):
    b, k = blocks_of_32(w)
    extreme = np.take_along_axis(b, np.abs(b).argmax(-1)[..., None], -1)
    d = f16(extreme / -8)
    q = np.clip(np.rint(b / np.where(d == 0, 1, d)), -8, 7)
    return (q * d).reshape(w.shape[0], -1)[:, :k]


def unquantized(w):
    return w


def is_linear(name, tensor):
    return tensor.ndim == 2 and name.endswith(".weight") and not any(
        s in name for s in ("embed_tokens", "pos_embed", "norm"))


class Fixture:
    def __init__(self, fixture):
        self.model, _ = load_model(fixture)
        self.weights = {k: v.clone() for k, v in self.model.state_dict().items()}
        self.ids = torch.from_numpy(np.load(os.path.join(fixture, "input_ids.npy"))).long()
        self.pixels = torch.from_numpy(np.load(os.path.join(fixture, "pixel_values.npy"))).float()
        self.grid = torch.from_numpy(np.load(os.path.join(fixture, "image_grid_thw.npy"))).long()
        self.golden = np.load(os.path.join(fixture, "logits_last.npy")).astype(np.float64).ravel()
        self.golden_top1 = np.load(os.path.join(fixture, "prompt_top20_ids.npy"))[..., 0].ravel()

    def evaluate(self, linear_format, perturb=None, embedding=q8_0):
        """(1 - cosine of the last logits, prompt top-1 agreement). linear_format(name) -> q8_0 or q4_0
        for each Linear weight; the embedding is q8_0 as in the runtime's quantized files, the rest f32."""
        state = {}
        for name, tensor in self.weights.items():
            w = tensor.numpy()
            if perturb is not None and w.ndim == 2:
                w = w * (1 + perturb * np.random.standard_normal(w.shape).astype(np.float32))
            if "embed_tokens" in name:
                w = embedding(w)
            elif is_linear(name, tensor):
                w = linear_format(name)(w)
            state[name] = torch.from_numpy(np.ascontiguousarray(w, dtype=np.float32))
        self.model.load_state_dict(state)
        with torch.no_grad():
            hidden = self.model(self.ids, pixel_values=self.pixels, image_grid_thw=self.grid, return_hidden=True)
            logits = self.model.compute_logits(hidden[0]).double().numpy()
        last = logits[-1]
        cos = last @ self.golden / np.linalg.norm(last) / np.linalg.norm(self.golden)
        return 1 - float(cos), float((logits.argmax(-1) == self.golden_top1).mean())


GROUPS = ["model.visual.blocks.", "model.visual.merger.", "model.visual.deepstack_merger_list.",
          "model.language_model.layers.0.", "model.language_model.layers.1.", "model.language_model.layers.2.",
          "q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj"]

POLICIES = {
    "every Linear q4_0 (q4_0)": lambda n: q4_0,
    "vision tower q8_0": lambda n: q8_0 if n.startswith("model.visual.") else q4_0,
    "first decoder layer q8_0": lambda n: q8_0 if n.startswith("model.language_model.layers.0.") else q4_0,
    "vision tower + first decoder layer q8_0 (q4)": lambda n: q8_0 if (
        n.startswith("model.visual.") or n.startswith("model.language_model.layers.0.")) else q4_0,
    "every Linear q8_0 (q8)": lambda n: q8_0,
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("fixture", nargs="?", default=DEFAULT_FIXTURE)
    parser.add_argument("--trials", type=int, default=12)
    args = parser.parse_args()
    fx = Fixture(args.fixture)
    print("1 - cosine with one group in q4_0 and the rest q8_0 / with one group in q8_0 and the rest q4_0")
    for g in GROUPS:
        alone = fx.evaluate(lambda n, g=g: q4_0 if g in n else q8_0)[0]
        spared = fx.evaluate(lambda n, g=g: q8_0 if g in n else q4_0)[0]
        print(f"  {g:38s} {alone:.5f}  {spared:.5f}")
    np.random.seed(0)
    print(f"per policy: 1 - cosine and top-1 agreement as quantized; 1 - cosine mean and worst over {args.trials} "
          "perturbed draws")
    for name, policy in POLICIES.items():
        cos, top1 = fx.evaluate(policy)
        draws = [fx.evaluate(policy, perturb=0.01)[0] for _ in range(args.trials)]
        print(f"  {name:46s} {cos:.4f} {top1:6.1%}  mean {np.mean(draws):.4f}  worst {np.max(draws):.4f}")
    top1 = [fx.evaluate(lambda n: unquantized, perturb=0.001, embedding=unquantized)[1] for _ in range(args.trials)]
    print(f"f32 weights perturbed by 0.1%: top-1 agreement mean {np.mean(top1):.1%}, worst {np.min(top1):.1%}")


if __name__ == "__main__":
    main()
