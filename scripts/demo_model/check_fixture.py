"""Check qwen3vl_torch.py + processor.py against the transformers golden fixture (qwen3vl-tiny).

Usage: /usr/bin/python3 scripts/demo_model/check_fixture.py [fixture_dir]
(default: fixtures/qwen3vl-tiny of the shared folder, $TAIHRI_SHARED_DIR or ../shared beside the
repository, as for scripts/test.sh)
Prints the max abs error per tensor with PASS/FAIL and exits non-zero on any failure. Tolerances are the
fixture README's "How to judge a runtime" values (manifest.json itself states none): pixel_values exact,
integer tensors exact, float32 activations 1e-4, logits 5e-4 (top-20 compared by id -> value).
"""

import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from processor import ImageProcessor  # noqa: E402
from qwen3vl_torch import Qwen3VL, Qwen3VLConfig  # noqa: E402
from safetensors_io import load_file  # noqa: E402

ACT_TOL = 1e-4
LOGIT_TOL = 5e-4
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get("TAIHRI_SHARED_DIR", os.path.join(REPO, "..", "shared"))
DEFAULT_FIXTURE = os.path.join(SHARED, "fixtures", "qwen3vl-tiny")


class Report:
    def __init__(self):
        self.failed = []

    def check(self, name, err, tol, extra=""):
        ok = err <= tol
        print(f"{'PASS' if ok else 'FAIL'}  {name:34s} max_abs={err:.3e}  tol={tol:.1e}  {extra}")
        if not ok:
            self.failed.append(name)

    def close(self, name, ours, ref, tol):
        ours = ours.detach().cpu().numpy() if torch.is_tensor(ours) else np.asarray(ours)
        ref = np.asarray(ref)
        if ours.shape != ref.shape:
            print(f"FAIL  {name:34s} shape {ours.shape} != {ref.shape}")
            self.failed.append(name)
            return
        self.check(name, float(np.abs(ours.astype(np.float64) - ref.astype(np.float64)).max()), tol)

    def equal(self, name, ours, ref):
        ours = ours.detach().cpu().numpy() if torch.is_tensor(ours) else np.asarray(ours)
        same = ours.shape == np.asarray(ref).shape and np.array_equal(ours, ref)
        detail = "" if same else f": {ours.tolist()} vs {np.asarray(ref).tolist()}"
        print(f"{'PASS' if same else 'FAIL'}  {name:34s} exact match{detail}")
        if not same:
            self.failed.append(name)

    def topk_by_id(self, name, logits, ref_ids, ref_vals, tol):
        """For every reference top-k id our logit must be within tol; an id of our own top-k that is not in
        the reference's may only sit within tol of the reference's k-th value (a near-tie at the border)."""
        logits = logits.detach().double()
        ref_ids_t = torch.as_tensor(ref_ids)
        err = float((logits.gather(-1, ref_ids_t) - torch.as_tensor(ref_vals).double()).abs().max())
        k = ref_ids_t.shape[-1]
        border_err = 0.0
        for row, ours_top in enumerate(logits.topk(k, dim=-1).indices.tolist()):
            outsiders = set(ours_top) - set(ref_ids_t[row].tolist())
            for i in outsiders:
                border_err = max(border_err, float(logits[row, i]) - float(ref_vals[row][-1]))
        self.check(name, max(err, border_err), tol, f"({logits.shape[0]} rows, top-{k} by id)")


def load_model(fixture):
    with open(os.path.join(fixture, "config.json")) as f:
        cfg_dict = json.load(f)
    config = Qwen3VLConfig.from_hf_dict(cfg_dict)
    model = Qwen3VL(config)
    weights = {k: v.float() for k, v in load_file(os.path.join(fixture, "model.safetensors")).items()}
    model.load_state_dict(weights, strict=True)
    return model.eval(), cfg_dict


def capture_forward(model, input_ids, pixel_values, grid):
    """One forward with hooks: returns the logits and the intermediate tensors the fixture stores."""
    vis, lm = model.model.visual, model.model.language_model
    got = {"blocks": [], "deepstack": [], "layer_in": [], "layer_out": []}
    hooks = [vis.patch_embed.register_forward_hook(lambda m, i, o: got.__setitem__("patch_embed", o)),
             vis.merger.register_forward_hook(lambda m, i, o: got.__setitem__("image_embeds", o)),
             lm.norm.register_forward_hook(lambda m, i, o: got.__setitem__("final", o)),
             lm.norm.register_forward_pre_hook(lambda m, i: got["layer_in"].append(i[0]))]
    hooks += [b.register_forward_hook(lambda m, i, o: got["blocks"].append(o)) for b in vis.blocks]
    hooks += [d.register_forward_hook(lambda m, i, o: got["deepstack"].append(o)) for d in vis.deepstack_merger_list]
    hooks += [layer.register_forward_pre_hook(lambda m, i: got["layer_in"].append(i[0])) for layer in lm.layers]
    hooks += [layer.register_forward_hook(lambda m, i, o: got["layer_out"].append(o)) for layer in lm.layers]
    try:
        got["logits"] = model(input_ids, pixel_values=pixel_values, image_grid_thw=grid)
    finally:
        for h in hooks:
            h.remove()
    return got


def last_logits(model, ids, pixel_values, grid):
    hidden = model(ids, pixel_values=pixel_values, image_grid_thw=grid, return_hidden=True)
    return model.compute_logits(hidden[:, -1])


def batched_check(rep, model, processor, fixture, prompt, pv, grid, ref_logits_last4):
    """Two right-padded batches vs per-sample runs: [prompt, prompt + extra text] (same image, the
    equal-size batched vision path) and [prompt, other image with a different grid + extra text]."""
    image_pad, extra = model.config.image_token_id, [74785, 419, 2168, 13]  # "Describe this image."
    n_pad_a = int((prompt == image_pad).sum())
    from PIL import Image
    crop = Image.open(os.path.join(fixture, "image.png")).convert("RGB").crop((0, 0, 192, 160))
    pv_b, grid_b = processor(crop)
    pv_b = torch.from_numpy(pv_b)
    n_pad_b = grid_b[1] * grid_b[2] // 4
    ids = prompt.tolist()
    first, last = ids.index(image_pad), len(ids) - 1 - ids[::-1].index(image_pad)
    with_extra = ids[:-5] + extra + ids[-5:]  # before <|im_end|>\n<|im_start|>assistant\n
    other = ids[:first] + [image_pad] * n_pad_b + ids[last + 1:-5] + extra + extra + ids[-5:]
    cases = [("same grid", [ids, with_extra], [pv, pv], [grid[0].tolist()] * 2),
             ("other grid", [ids, other], [pv, pv_b], [grid[0].tolist(), list(grid_b)])]
    print(f"batched: sample A {len(ids)} tokens ({n_pad_a} image tokens); other-grid sample "
          f"{len(other)} tokens, grid {grid_b}")
    for label, seqs, pvs, grids in cases:
        length = max(len(s) for s in seqs)
        input_ids = torch.zeros(len(seqs), length, dtype=torch.long)
        mask = torch.zeros(len(seqs), length, dtype=torch.long)
        for i, s in enumerate(seqs):
            input_ids[i, :len(s)] = torch.tensor(s)
            mask[i, :len(s)] = 1
        input_ids[mask == 0] = 151643  # pad id; masked anyway
        with torch.no_grad():
            hidden = model(input_ids, mask, torch.cat(pvs), torch.tensor(grids), return_hidden=True)
            diff_h, diff_l = 0.0, 0.0
            for i, s in enumerate(seqs):
                single = model(torch.tensor([s]), pixel_values=pvs[i], image_grid_thw=torch.tensor([grids[i]]),
                               return_hidden=True)[0]
                n = len(s)
                diff_h = max(diff_h, float((hidden[i, :n] - single).abs().max()))
                diff_l = max(diff_l, float((model.compute_logits(hidden[i, n - 4:n]) -
                                            model.compute_logits(single[n - 4:])).abs().max()))
            rep.close(f"batch[{label}] A logits_last4 vs gold",
                      model.compute_logits(hidden[0, len(ids) - 4:len(ids)]), ref_logits_last4, LOGIT_TOL)
        rep.check(f"batch[{label}] hidden vs single", diff_h, ACT_TOL)
        rep.check(f"batch[{label}] logits4 vs single", diff_l, LOGIT_TOL)


def main():
    fixture = sys.argv[1] if len(sys.argv) > 1 else DEFAULT_FIXTURE
    torch.set_num_threads(2)
    g = lambda name: np.load(os.path.join(fixture, name))  # noqa: E731
    rep = Report()
    model, cfg_dict = load_model(fixture)
    ok_cfg = Qwen3VLConfig.from_hf_dict(cfg_dict).to_hf_dict() == cfg_dict
    print(f"{'PASS' if ok_cfg else 'FAIL'}  config.json round trip (from_hf_dict -> to_hf_dict)")
    if not ok_cfg:
        rep.failed.append("config round trip")

    with open(os.path.join(fixture, "preprocessor_config.json")) as f:
        processor = ImageProcessor.from_dict(json.load(f))
    pv, grid = processor(os.path.join(fixture, "image.png"))
    rep.close("pixel_values", pv, g("pixel_values.npy"), 0.0)
    rep.equal("image_grid_thw", np.array([grid]), g("image_grid_thw.npy"))
    pv_r, grid_r = processor(os.path.join(fixture, "resize_case_image.png"))
    rep.equal("resize_case_image_grid_thw", np.array([grid_r]), g("resize_case_image_grid_thw.npy"))
    diff = np.abs(pv_r - g("resize_case_pixel_values.npy"))
    print(f"INFO  resize_case_pixel_values (loose) max_abs={diff.max():.3e}, "
          f"{int((diff > 0).sum())} of {diff.size} elements differ")

    input_ids = torch.from_numpy(g("input_ids.npy"))
    pv, grid = torch.from_numpy(pv), torch.tensor([grid])
    position_ids, deltas = model.get_rope_index(input_ids, grid)
    rep.equal("position_ids", position_ids, g("position_ids.npy"))
    rep.equal("rope_deltas", deltas, g("rope_deltas.npy"))
    gen_ref = g("generated_ids.npy")
    full_ids = torch.cat([input_ids, torch.from_numpy(gen_ref[None, :-1])], dim=1)
    rep.equal("full_position_ids", model.get_rope_index(full_ids, grid)[0], g("full_position_ids.npy"))

    vis, lm = model.model.visual, model.model.language_model
    with torch.no_grad():
        got = capture_forward(model, input_ids, pv, grid)
        grids = [tuple(grid[0].tolist())]
        rep.close("vision_patch_embed", got["patch_embed"], g("vision_patch_embed.npy"), ACT_TOL)
        rep.close("vision_pos_embeds", vis.pos_embeds(grids), g("vision_pos_embeds.npy"), ACT_TOL)
        rep.close("vision_rotary_freqs", vis.rotary_freqs(grids), g("vision_rotary_freqs.npy"), ACT_TOL)
        for i, out in enumerate(got["blocks"]):
            rep.close(f"vision_block{i}", out, g(f"vision_block{i}.npy"), ACT_TOL)
        for j, out in enumerate(got["deepstack"]):
            rep.close(f"vision_deepstack{j}", out, g(f"vision_deepstack{j}.npy"), ACT_TOL)
        rep.close("vision_image_embeds", got["image_embeds"], g("vision_image_embeds.npy"), ACT_TOL)
        rep.close("text_inputs_embeds", got["layer_in"][0][0], g("text_inputs_embeds.npy"), ACT_TOL)
        cos, sin = lm.rotary_emb(position_ids)
        rep.close("text_rope_cos", cos[0], g("text_rope_cos.npy"), ACT_TOL)
        rep.close("text_rope_sin", sin[0], g("text_rope_sin.npy"), ACT_TOL)
        for i, out in enumerate(got["layer_out"]):
            rep.close(f"text_layer{i}_out", out[0], g(f"text_layer{i}_out.npy"), ACT_TOL)
            if i < len(got["deepstack"]):
                rep.close(f"text_layer{i}_after_deepstack", got["layer_in"][i + 1][0],
                          g(f"text_layer{i}_after_deepstack.npy"), ACT_TOL)
        rep.close("text_final_hidden", got["final"][0], g("text_final_hidden.npy"), ACT_TOL)
        logits = got["logits"][0]
        rep.close("logits_last", logits[-1], g("logits_last.npy"), LOGIT_TOL)
        rep.close("logits_last4", logits[-4:], g("logits_last4.npy"), LOGIT_TOL)
        rep.topk_by_id("prompt_top20", logits, g("prompt_top20_ids.npy"), g("prompt_top20_logits.npy"), LOGIT_TOL)
        rep.close("prompt_logsumexp", torch.logsumexp(logits, -1), g("prompt_logsumexp.npy"), LOGIT_TOL)
        del got, logits

        # Teacher-forced decode steps (prompt + first 15 reference tokens, one no-cache forward).
        hidden = model(full_ids, pixel_values=pv, image_grid_thw=grid, return_hidden=True)[0]
        steps = model.compute_logits(hidden[input_ids.shape[1] - 1:])
        rep.topk_by_id("gen_step_top20 (teacher forced)", steps, g("gen_step_top20_ids.npy"),
                       g("gen_step_top20_logits.npy"), LOGIT_TOL)
        rep.close("gen_step_logsumexp", torch.logsumexp(steps, -1), g("gen_step_logsumexp.npy"), LOGIT_TOL)

        # Greedy generation, no KV cache: re-run the whole sequence each step.
        ids = input_ids
        for _ in range(len(gen_ref)):
            next_id = last_logits(model, ids, pv, grid).argmax(-1)
            ids = torch.cat([ids, next_id[:, None]], dim=1)
        rep.equal("generated_ids (greedy, 16)", ids[0, input_ids.shape[1]:], gen_ref)

    batched_check(rep, model, processor, fixture, input_ids[0], pv, grid, g("logits_last4.npy"))

    if rep.failed:
        print(f"\nFAILED: {', '.join(rep.failed)}")
        sys.exit(1)
    print("\nALL PASS")


if __name__ == "__main__":
    main()
