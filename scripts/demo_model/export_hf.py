"""Export a qwen3vl_torch.Qwen3VL as a Hugging Face model folder (what `taihri convert` and transformers read).

Writes config.json (qwen3_vl layout with text_config / vision_config, `extra_config` keys merged at the top
level), model.safetensors (HF names, float32 or bfloat16, no lm_head.weight when tied), tokenizer.json
(copied), preprocessor_config.json and generation_config.json.

Run this file to round-trip test the exporter: a random small model is exported, reloaded with the own
safetensors reader into a fresh model, and must give the same logits.
"""

import json
import os
import shutil
import sys
import tempfile

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from qwen3vl_torch import Qwen3VL, Qwen3VLConfig  # noqa: E402
from safetensors_io import load_file, save_file  # noqa: E402

_DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}


def _write_json(path, obj):
    with open(path, "w", encoding="utf-8") as f:
        json.dump(obj, f, indent=2, ensure_ascii=False)
        f.write("\n")


def export_hf(model: Qwen3VL, config_dict, out_dir, tokenizer_json_path, preprocessor_dict,
              generation_dict=None, extra_config=None, dtype="float32"):
    """Write the HF folder `out_dir`. config_dict: the model's HF config dict (None = model.config.to_hf_dict());
    dtype: "float32" or "bfloat16" for the weights. Returns the config dict written."""
    if dtype not in _DTYPES:
        raise ValueError(f"dtype must be one of {sorted(_DTYPES)}")
    config = dict(model.config.to_hf_dict() if config_dict is None else config_dict)
    config.update(extra_config or {})
    config["torch_dtype"] = dtype
    parsed = Qwen3VLConfig.from_hf_dict(config)
    mine = model.config
    if (parsed.text, parsed.vision, parsed.tie_word_embeddings) != (mine.text, mine.vision, mine.tie_word_embeddings):
        raise ValueError("config_dict does not describe this model (text/vision config or tying differ)")

    os.makedirs(out_dir, exist_ok=True)
    tensors = {name: t.detach().to(_DTYPES[dtype]) for name, t in model.state_dict().items()}
    save_file(tensors, os.path.join(out_dir, "model.safetensors"), metadata={"format": "pt"})
    _write_json(os.path.join(out_dir, "config.json"), config)
    shutil.copyfile(tokenizer_json_path, os.path.join(out_dir, "tokenizer.json"))
    _write_json(os.path.join(out_dir, "preprocessor_config.json"), preprocessor_dict)
    text = config["text_config"]
    generation = generation_dict or {"bos_token_id": text.get("bos_token_id"),
                                     "eos_token_id": text.get("eos_token_id"), "do_sample": False}
    _write_json(os.path.join(out_dir, "generation_config.json"), generation)
    return config


def load_hf(folder) -> Qwen3VL:
    """Fresh Qwen3VL from an exported folder (weights upcast to float32)."""
    with open(os.path.join(folder, "config.json")) as f:
        model = Qwen3VL(Qwen3VLConfig.from_hf_dict(json.load(f)))
    weights = {k: v.float() for k, v in load_file(os.path.join(folder, "model.safetensors")).items()}
    model.load_state_dict(weights, strict=True)
    return model.eval()


def _round_trip_test():
    from processor import ImageProcessor

    torch.manual_seed(0)
    torch.set_num_threads(2)
    hf = {"text_config": {"hidden_size": 64, "num_hidden_layers": 2, "num_attention_heads": 4,
                          "num_key_value_heads": 2, "head_dim": 16, "intermediate_size": 96, "vocab_size": 300,
                          "rope_scaling": {"rope_type": "default", "mrope_interleaved": True,
                                           "mrope_section": [4, 2, 2]}, "rope_theta": 10000.0},
          "vision_config": {"depth": 2, "hidden_size": 32, "num_heads": 2, "intermediate_size": 64,
                            "out_hidden_size": 64, "num_position_embeddings": 64, "deepstack_visual_indexes": [0]},
          "image_token_id": 290, "video_token_id": 291, "vision_start_token_id": 288, "vision_end_token_id": 289}
    model = Qwen3VL(Qwen3VLConfig.from_hf_dict(hf))
    model.init_weights()
    model.eval()
    grid = torch.tensor([[1, 4, 6]])
    pixels = torch.randn(24, 1536)
    ids = torch.tensor([[1, 2, 288] + [290] * 6 + [289, 3, 4, 5]])
    with torch.no_grad():
        ref = model(ids, pixel_values=pixels, image_grid_thw=grid)
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        tok = os.path.join(tmp, "tok.json")
        _write_json(tok, {"version": "1.0", "model": {"type": "BPE", "vocab": {}, "merges": []}})
        for dtype in ("float32", "bfloat16"):
            out = os.path.join(tmp, dtype)
            export_hf(model, model.config.to_hf_dict(), out, tok, ImageProcessor().to_dict(),
                      extra_config={"taihri_task": {"unified_focal": 200.0}}, dtype=dtype)
            names = set(load_file(os.path.join(out, "model.safetensors")))
            back = load_hf(out)
            with torch.no_grad():
                got = back(ids, pixel_values=pixels, image_grid_thw=grid)
                # bf16 export: compare with the same model whose weights were rounded to bf16
                rounded = Qwen3VL(model.config)
                rounded.load_state_dict({k: v.to(_DTYPES[dtype]).float() for k, v in model.state_dict().items()})
                want = rounded.eval()(ids, pixel_values=pixels, image_grid_thw=grid)
            err = float((got - want).abs().max())
            with open(os.path.join(out, "config.json")) as f:
                cfg = json.load(f)
            good = (err == 0.0 and "lm_head.weight" not in names and names == set(model.state_dict())
                    and cfg["taihri_task"] == {"unified_focal": 200.0} and cfg["torch_dtype"] == dtype)
            ok &= good
            print(f"{'PASS' if good else 'FAIL'}  export {dtype}: {len(names)} tensors, no lm_head, "
                  f"logits max_abs vs source={err:.3e} (vs unrounded source {float((got - ref).abs().max()):.3e})")
    if not ok:
        sys.exit(1)


if __name__ == "__main__":
    _round_trip_test()
