"""Trains the demo model: a small Qwen3-VL (ViT with DeepStack, Qwen3 decoder with MRoPE) on
synthetic close-range images rendered on the fly (synth.py), in TAIHRI's prompts and output format
(tasks.py), then exports a Hugging Face folder that `taihri convert` reads like any checkpoint.

    /usr/bin/python3 scripts/demo_model/train.py --out build-demo-train --minutes 100

The run is time-boxed: the learning-rate schedule follows the elapsed fraction of --minutes, so a
slower machine trains on fewer examples instead of running longer. A checkpoint is written every
--checkpoint-minutes; --resume continues one.
"""
import argparse
import json
import math
import os
import time

import numpy as np
import torch

import synth
from build_tokenizer import ByteTokenizer, build as build_tokenizer_json
from export_hf import export_hf, load_hf
from processor import preprocess
from qwen3vl_torch import Qwen3VL, Qwen3VLConfig
from tasks import ChatEncoder, answer_text, sample_request, NUM_BINS

UNIFIED_FOCAL = 200.0
# Focal-unified inputs are about 150-230 px wide; these limits keep smart_resize from
# upscaling them or growing the encoder's grid beyond the learned position table (16x16).
TASK_MIN_PIXELS = 8192
TASK_MAX_PIXELS = 65536
VOLUME = ((-2.5, 2.5), (-2.5, 2.5), (0.0, 4.0))

TOKENIZER = ByteTokenizer()


def demo_hf_config():
    """config.json of the demo model (Hugging Face qwen3_vl layout)."""
    tid = TOKENIZER.id
    return {
        "architectures": ["Qwen3VLForConditionalGeneration"],
        "model_type": "qwen3_vl",
        "image_token_id": tid("<|image_pad|>"),
        "video_token_id": tid("<|video_pad|>"),
        "vision_start_token_id": tid("<|vision_start|>"),
        "vision_end_token_id": tid("<|vision_end|>"),
        "tie_word_embeddings": True,
        "text_config": {
            "model_type": "qwen3_vl_text", "attention_bias": False, "attention_dropout": 0.0,
            "bos_token_id": tid("<|endoftext|>"), "eos_token_id": tid("<|im_end|>"),
            "head_dim": 64, "hidden_act": "silu", "hidden_size": 256, "intermediate_size": 768,
            "max_position_embeddings": 4096, "num_attention_heads": 4, "num_hidden_layers": 4,
            "num_key_value_heads": 2, "rms_norm_eps": 1e-6,
            "rope_scaling": {"mrope_interleaved": True, "mrope_section": [12, 10, 10], "rope_type": "default"},
            "rope_theta": 10000.0, "tie_word_embeddings": True, "vocab_size": TOKENIZER.vocab_size,
        },
        "vision_config": {
            "model_type": "qwen3_vl", "deepstack_visual_indexes": [1, 2], "depth": 4,
            "hidden_act": "gelu_pytorch_tanh", "hidden_size": 128, "in_channels": 3,
            "intermediate_size": 512, "num_heads": 4, "num_position_embeddings": 256,
            "out_hidden_size": 256, "patch_size": 16, "spatial_merge_size": 2, "temporal_patch_size": 2,
        },
    }


def task_config():
    (x0, x1), (y0, y1), (z0, z1) = VOLUME
    return {"unified_focal": UNIFIED_FOCAL, "min_pixels": TASK_MIN_PIXELS, "max_pixels": TASK_MAX_PIXELS,
            "system_prompt": "", "bin_decoding": "median", "volume_x_min": x0, "volume_x_max": x1,
            "volume_y_min": y0, "volume_y_max": y1, "volume_z_min": z0, "volume_z_max": z1}


PREPROCESSOR = {
    "min_pixels": TASK_MIN_PIXELS, "max_pixels": TASK_MAX_PIXELS, "patch_size": 16, "temporal_patch_size": 2,
    "merge_size": 2, "image_mean": [0.5, 0.5, 0.5], "image_std": [0.5, 0.5, 0.5], "rescale_factor": 1 / 255,
    "resample": 3, "do_resize": True, "do_rescale": True, "do_normalize": True, "do_convert_rgb": True,
    "image_processor_type": "Qwen2VLImageProcessor",
}


def training_example(encoder, seed, split, index, facing_share=synth.FACING_SHARE):
    """One chat: rendered image -> pixel rows, ids, scored-position mask, the answer's joints."""
    sample = synth.make_sample(seed, split, index, unified_focal=UNIFIED_FOCAL, facing_share=facing_share)
    rng = np.random.default_rng([seed, index, 7 if split == "train" else 11])
    prompt, joints = sample_request(rng)
    height, width = sample.image.shape[:2]
    answer = answer_text(joints, sample.joints2d, sample.joints3d, width, height, VOLUME)
    pixels, grid = preprocess(sample.image, min_pixels=TASK_MIN_PIXELS, max_pixels=TASK_MAX_PIXELS)
    image_tokens = int(np.prod(grid)) // 4
    ids, mask = encoder.encode(prompt, image_tokens, answer)
    cells = joint_cells(sample, grid)
    return {"pixels": pixels, "grid": grid, "ids": ids, "mask": mask, "joints": joints,
            "xyz": sample.joints3d, "uv": sample.joints2d[joints], "size": (width, height), "cells": cells,
            "pointers": pointer_targets(ids, encoder.image_start, cells), "facing": facing_target(sample.joints3d)}


JOINT = {name: j for j, name in enumerate(synth.JOINT_NAMES)}
JOINT_IDS = {TOKENIZER.id(f"<|{name}|>"): j for j, name in enumerate(synth.JOINT_NAMES)}
BIN0 = TOKENIZER.id("<0>")


def pointer_targets(ids, image_start, cells):
    """(query position, key position, layer) rows for the pointer loss, the key being the image
    token whose cell holds an in-frame joint: in layer 0, the joint's own name token in the answer
    (whose embedding says which joint, so the query needs no context); in layer 1, every position
    whose next token is one of that joint's bins."""
    cell_of = {int(j): int(t) for t, j in cells[cells[:, 7] == 1, :2]}
    rows, joint = [], None
    for t, token in enumerate(ids.tolist()):
        if token in JOINT_IDS:
            joint = JOINT_IDS[token]
            if joint in cell_of:
                rows.append((t, image_start + cell_of[joint], 0))
        elif BIN0 <= token < BIN0 + NUM_BINS and joint in cell_of:
            rows.append((t - 1, image_start + cell_of[joint], 1))
    return np.array(rows, dtype=np.int64).reshape(-1, 3)


def token_offsets(grids):
    """Where each image's merged tokens start in a batch's concatenated image tokens (2x2 merge)."""
    return np.cumsum([0] + [int(np.prod(g)) // 4 for g in grids.tolist()])


def joint_cells(sample, grid):
    """Targets of the training-only auxiliary head: per in-frame joint, the merged image token
    whose 32x32 cell holds it (smart_resize scales the image proportionally, so the cell follows
    from the joint's fraction of the image), its position as a fraction of the image and its 3D
    location as a fraction of the interaction volume. The 8 neighbouring tokens also learn where
    the joint is (exact = 0), so a decoder that looks one cell off still reads the right place.
    Rows (token, joint, u, v, x, y, z, exact)."""
    _, grid_h, grid_w = (int(g) for g in np.asarray(grid).reshape(3))
    rows_t, cols_t = grid_h // 2, grid_w // 2
    height, width = sample.image.shape[:2]
    (x0, x1), (y0, y1), (z0, z1) = VOLUME
    cells = []
    for j, ((u, v), (x, y, z)) in enumerate(zip(sample.joints2d, sample.joints3d)):
        if not (0 <= u < width and 0 <= v < height):
            continue
        row, col = min(int(v / height * rows_t), rows_t - 1), min(int(u / width * cols_t), cols_t - 1)
        where = (u / width, v / height, (x - x0) / (x1 - x0), (y - y0) / (y1 - y0), (z - z0) / (z1 - z0))
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = row + dr, col + dc
                if 0 <= r < rows_t and 0 <= c < cols_t:
                    cells.append((r * cols_t + c, j) + where + (float(dr == 0 and dc == 0),))
    return np.array(cells, dtype=np.float64).reshape(-1, 8)


def facing_target(joints3d):
    """(faces the camera, weight) of the person: the torso's forward normal (shoulder line x
    spine, right-handed) against the line of sight to the chest. Without this signal the model
    learnt that the joint on the image's right is the person's left, and swapped the sides of
    almost every person seen from behind. Side views (normal across the line of sight) weigh
    little, because their sides are not decided by facing."""
    across = joints3d[JOINT["left_shoulder"]] - joints3d[JOINT["right_shoulder"]]
    up = joints3d[JOINT["neck"]] - joints3d[JOINT["pelvis"]]
    forward = np.cross(across, up)
    chest = joints3d[JOINT["spine3"]]
    f = -float(np.dot(forward, chest)) / max(1e-9, float(np.linalg.norm(forward) * np.linalg.norm(chest)))
    return (float(f > 0), min(1.0, 3.0 * abs(f)))


FACING_HEAD_WEIGHT = 2.0


class JointCellHead(torch.nn.Module):
    """Training-only dense supervision of the vision tower: from each merged image token (what the
    decoder receives), whether each joint lies in its cell, and where (2D and 3D). The decoder
    still has to learn to read these features; the head is not exported."""

    def __init__(self, width, joints=len(synth.JOINT_NAMES)):
        super().__init__()
        self.joints = joints
        self.proj = torch.nn.Linear(width, joints * 6)
        self.facing = torch.nn.Linear(width, 1)

    def facing_loss(self, image_embeds, cells, grids, facing):
        """Every token near the person (the joints' cells and their neighbours) says whether the
        person faces the camera: the token the decoder reads for a joint must know which side it
        is on. The tokens around the head, where the face or the back of the head shows, count
        again on their own."""
        near_head = np.isin(cells[:, 1], (JOINT["head"], JOINT["neck"]))
        return (self._facing_bce(image_embeds, cells[:, 0], grids, facing)
                + FACING_HEAD_WEIGHT * self._facing_bce(image_embeds, cells[near_head, 0], grids, facing))

    def _facing_bce(self, image_embeds, token_column, grids, facing):
        tokens = np.unique(token_column.astype(np.int64))
        if len(tokens) == 0:
            return image_embeds.sum() * 0.0
        image = np.searchsorted(token_offsets(grids), tokens, side="right") - 1
        target = torch.from_numpy(facing[image, 0]).float()
        weight = torch.from_numpy(facing[image, 1]).float()
        logits = self.facing(image_embeds[torch.from_numpy(tokens)])[:, 0]
        bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, target, reduction="none")
        return (weight * bce).sum() / weight.sum().clamp(min=1e-6)

    def loss(self, image_embeds, cells, grids, facing):
        return self.joint_loss(image_embeds, cells, grids) + self.facing_loss(image_embeds, cells, grids, facing)

    def joint_loss(self, image_embeds, cells, grids):
        pred = self.proj(image_embeds).view(-1, self.joints, 6)
        neighbours, cells = cells, cells[cells[:, 7] == 1]
        presence = torch.zeros(pred.shape[:2])
        token = torch.from_numpy(cells[:, 0].astype(np.int64))
        joint = torch.from_numpy(cells[:, 1].astype(np.int64))
        presence[token, joint] = 1.0
        bce = torch.nn.functional.binary_cross_entropy_with_logits(pred[..., 0], presence,
                                                                   pos_weight=torch.tensor(8.0))
        if len(cells) == 0:
            return bce
        # Each joint also competes across its image's tokens, which is what the decoder's choice is.
        offsets = token_offsets(grids)
        image = np.searchsorted(offsets, cells[:, 0], side="right") - 1
        across = []
        for b in range(len(offsets) - 1):
            rows = np.nonzero(image == b)[0]
            if len(rows):
                logits = pred[offsets[b]:offsets[b + 1], joint[rows], 0].T  # [joints, tokens]
                across.append(torch.nn.functional.cross_entropy(logits, token[rows] - int(offsets[b]),
                                                                reduction="sum"))
        token_ce = torch.stack(across).sum() / len(cells)
        around = torch.from_numpy(neighbours[:, 0].astype(np.int64))
        around_joint = torch.from_numpy(neighbours[:, 1].astype(np.int64))
        where = torch.from_numpy(neighbours[:, 2:7]).float()
        return bce + token_ce + 5.0 * (pred[around, around_joint, 1:] - where).abs().mean()


def use_linear_patch_embed(model):
    """The patch embedding's Conv3d (kernel = stride) is a Linear over the flattened 1536-row; with
    training-time backward passes torch's CPU Conv3d is about 3x slower here. Same weights, so
    the export is unchanged."""
    proj = model.model.visual.patch_embed.proj

    def forward(pixel_values):
        return torch.nn.functional.linear(pixel_values.reshape(pixel_values.shape[0], -1),
                                          proj.weight.reshape(proj.out_channels, -1), proj.bias)

    model.model.visual.patch_embed.forward = forward


@torch.no_grad()
def cell_accuracy(model, cell_head, images):
    """Share of in-frame joints whose most confident token is the one that holds them, the same
    for the people seen from behind alone, and the share of images whose facing the mean facing
    logit of the person's tokens gets right."""
    model.eval()
    pixels, grids, cells, _ = collate_vision(images)
    embeds, _ = model.model.visual(pixels, grids)
    pred = cell_head.proj(embeds).view(-1, cell_head.joints, 6)[..., 0]
    facing_logits = cell_head.facing(embeds)[:, 0]
    offsets = token_offsets(grids)
    hits, away_hits, away_joints, facing_hits = 0, 0, 0, 0
    for b, e in enumerate(images):
        block = pred[offsets[b]:offsets[b + 1]]
        exact = e["cells"][e["cells"][:, 7] == 1]
        mine = sum(int(block[:, int(j)].argmax()) == int(t) for t, j in exact[:, :2])
        hits += mine
        if e["facing"][0] == 0:
            away_hits += mine
            away_joints += len(exact)
        tokens = np.unique(e["cells"][:, 0].astype(np.int64))
        if len(tokens):
            facing_hits += int((facing_logits[offsets[b] + torch.from_numpy(tokens)].mean() > 0) == (e["facing"][0] == 1))
    model.train()
    joints = max(1, sum(int((e["cells"][:, 7] == 1).sum()) for e in images))
    return round(hits / joints, 3), round(away_hits / max(1, away_joints), 3), round(facing_hits / len(images), 3)


def train_vision(model, cell_head, optimizer, args, log, save, first_image):
    """Phase 1 (--vision-minutes): the vision tower and the joint-cell head alone, on their own
    cosine schedule from --vision-lr, so that the decoder later reads features that already
    localise joints. Its
    images are indexes 10,000,000 + first_image on of the "vision" split (--extra-images draws
    from 0 on), so resumed phases never repeat an image. For its first --head-minutes only the
    head learns, so that a fresh head (--init-from) does not send noise into a trained tower."""
    val = [vision_example(args.seed + 1, i) for i in range(96)]
    start, step, index = time.time(), 0, first_image
    last_save = start
    losses, facing_losses = [], []
    while time.time() - start < args.vision_minutes * 60:
        lr = learning_rate((time.time() - start) / (args.vision_minutes * 60), args.vision_lr)
        for group in optimizer.param_groups:
            group["lr"] = lr
        if time.time() - last_save > args.checkpoint_minutes * 60:
            save(index)
            last_save = time.time()
        images = [vision_example(args.seed, 10_000_000 + index + i, args.vision_facing_share)
                  for i in range(args.vision_batch)]
        index += args.vision_batch
        pixels, grids, cells, facing = collate_vision(images)
        with torch.set_grad_enabled(time.time() - start >= args.head_minutes * 60):
            embeds, _ = model.model.visual(pixels, grids)
        facing_loss = cell_head.facing_loss(embeds, cells, grids, facing)
        loss = cell_head.joint_loss(embeds, cells, grids) + facing_loss
        optimizer_step(optimizer, loss, list(model.parameters()) + list(cell_head.parameters()))
        step += 1
        losses.append(loss.item())
        facing_losses.append(facing_loss.item())
        if step % 50 == 0:
            record = {"vision_step": step, "vision_minutes": round((time.time() - start) / 60, 2),
                      "cell_loss": round(float(np.mean(losses)), 4),
                      "facing_loss": round(float(np.mean(facing_losses)), 4), "images": index, "lr": lr}
            if step % 200 == 0:
                record["cell_accuracy"], record["cell_accuracy_away"], record["facing_accuracy"] = \
                    cell_accuracy(model, cell_head, val)
            losses, facing_losses = [], []
            print(json.dumps(record), flush=True)
            log.write(json.dumps(record) + "\n")
            log.flush()
    accuracy, away, facing = cell_accuracy(model, cell_head, val)
    print(json.dumps({"vision_done_steps": step, "cell_accuracy": accuracy, "cell_accuracy_away": away,
                      "facing_accuracy": facing}), flush=True)
    return index


class VisionTap:
    """Keeps the merged image embeddings of the last forward pass (for JointCellHead)."""

    def __init__(self, model):
        self.image_embeds = None
        model.model.visual.register_forward_hook(self._keep)

    def _keep(self, module, inputs, output):
        self.image_embeds = output[0]


def vision_example(seed, index, facing_share=synth.FACING_SHARE):
    """An image for the joint-cell head alone: the vision tower learns from many more images per
    step than the decoder reads, for a quarter of the step's time."""
    sample = synth.make_sample(seed, "vision", index, unified_focal=UNIFIED_FOCAL, facing_share=facing_share)
    pixels, grid = preprocess(sample.image, min_pixels=TASK_MIN_PIXELS, max_pixels=TASK_MAX_PIXELS)
    return {"pixels": pixels, "grid": grid, "cells": joint_cells(sample, grid),
            "facing": facing_target(sample.joints3d)}


def collate_vision(examples):
    pixels = torch.from_numpy(np.concatenate([e["pixels"] for e in examples]))
    grids = torch.tensor(np.stack([np.asarray(e["grid"]).reshape(3) for e in examples]), dtype=torch.long)
    offsets = token_offsets(grids)
    cells = np.concatenate([e["cells"] + np.array([offsets[b], 0, 0, 0, 0, 0, 0, 0]) for b, e in enumerate(examples)])
    facing = np.array([e["facing"] for e in examples], dtype=np.float64).reshape(-1, 2)
    return pixels, grids, cells, facing


def collate(examples, pad_id):
    length = max(len(e["ids"]) for e in examples)
    ids = torch.full((len(examples), length), pad_id, dtype=torch.long)
    attention = torch.zeros((len(examples), length), dtype=torch.long)
    scored = torch.zeros((len(examples), length), dtype=torch.bool)
    for b, e in enumerate(examples):
        n = len(e["ids"])
        ids[b, :n] = torch.from_numpy(e["ids"])
        attention[b, :n] = 1
        scored[b, :n] = torch.from_numpy(e["mask"])
    # Joint cells with token indexes into the concatenated image tokens of the batch.
    pixels, grids, cells, facing = collate_vision(examples)
    pointers = np.concatenate([np.column_stack([np.full(len(e["pointers"]), b), e["pointers"]])
                               for b, e in enumerate(examples)]).reshape(-1, 4)
    return ids, attention, scored, pixels, grids, cells, pointers, facing


def soft_targets(target_ids, vocab, bin0, sigma):
    """One-hot targets, except bins: a Gaussian over neighbouring bins, so that a near miss costs
    less than a far one (the bins are ordinal; the vocabulary does not know it)."""
    q = torch.zeros((target_ids.numel(), vocab))
    is_bin = (target_ids >= bin0) & (target_ids < bin0 + NUM_BINS)
    plain = ~is_bin
    q[plain.nonzero(as_tuple=True)[0], target_ids[plain]] = 1.0
    if is_bin.any():
        centre = (target_ids[is_bin] - bin0).float().unsqueeze(1)
        n = torch.arange(NUM_BINS).float().unsqueeze(0)
        g = torch.exp(-0.5 * ((n - centre) / sigma) ** 2)
        q[is_bin.nonzero(as_tuple=True)[0], bin0:bin0 + NUM_BINS] = g / g.sum(1, keepdim=True)
    return q


def ordinal_bin_init(model, bin0, generator):
    """Bins start with embeddings that vary smoothly with their value (sines of 16 periods from
    2000 down to 20 bins, spread over all dimensions), so neighbouring bins begin close."""
    emb = model.get_input_embeddings().weight
    d = emb.shape[1]
    n = torch.arange(NUM_BINS).float().unsqueeze(1)
    periods = 2000.0 / (100.0 ** (torch.arange(16).float() / 15))
    angles = 2 * math.pi * n / periods.unsqueeze(0)
    features = torch.cat([torch.sin(angles), torch.cos(angles)], dim=1)
    spread = torch.linalg.qr(torch.randn(d, 32, generator=generator))[0].T
    with torch.no_grad():
        scale = emb.std().item()
        emb[bin0:bin0 + NUM_BINS] = scale * (0.3 * torch.randn(NUM_BINS, d, generator=generator)
                                             + math.sqrt(d / 32) * features @ spread)


POINTER_LAYERS = (0, 1)


def pointer_loss(model, pointers):
    """Teaches head 0 of decoder layers 0 and 1 (pointer_targets) to look at the image token that
    holds the joint being answered: the decoder then only has to read the place off that token.
    Returns the loss and each layer's mean attention on that token."""
    losses, masses = [], []
    for layer in POINTER_LAYERS:
        probs = model.model.language_model.layers[layer].self_attn.probs  # [B, H, L, L]
        rows = pointers[pointers[:, 3] == layer]
        p = probs[rows[:, 0], 0, rows[:, 1], rows[:, 2]]
        losses.append(-torch.log(p + 1e-6).mean())
        masses.append(round(float(p.mean()), 3))
    return torch.stack(losses).mean(), masses


def scored_loss(model, batch, bin0, sigma):
    ids, attention, scored, pixels, grids = batch[:5]
    hidden = model(ids, attention, pixels, grids, return_hidden=True)  # [B, L, D]
    # Position t predicts token t + 1.
    predict_at = scored[:, 1:]
    h = hidden[:, :-1][predict_at]
    target = ids[:, 1:][predict_at]
    logits = h @ model.get_input_embeddings().weight.T
    q = soft_targets(target, logits.shape[1], bin0, sigma)
    loss = -(q * torch.log_softmax(logits, dim=-1)).sum(1).mean()
    return loss, logits, target


def bin_value_loss(logits, target, bin0):
    """Mean |expected bin - true bin| / 1000 over the bin positions (softmax over the bins alone):
    unlike the cross-entropy, its gradient says in which direction a wrong guess lies."""
    is_bin = (target >= bin0) & (target < bin0 + NUM_BINS)
    p = torch.softmax(logits[is_bin, bin0:bin0 + NUM_BINS], dim=-1)
    expected = p @ torch.arange(NUM_BINS, dtype=p.dtype)
    return (expected - (target[is_bin] - bin0).to(p.dtype)).abs().mean() / NUM_BINS


def bins_to_metres(n, lo, hi):
    return n / (NUM_BINS - 1) * (hi - lo) + lo


@torch.no_grad()
def teacher_forced_errors(model, examples, pad_id, bin0):
    """Mean 3D (mm) and 2D (px) joint errors of the argmax bins with the true answer as context: a
    cheap progress signal (the real evaluation decodes free-running in C++)."""
    model.eval()
    errors, errors_2d = [], []
    for start in range(0, len(examples), 8):
        chunk = examples[start:start + 8]
        _, logits, target = scored_loss(model, collate(chunk, pad_id), bin0, 1.0)
        is_bin = (target >= bin0) & (target < bin0 + NUM_BINS)
        guess = logits[:, bin0:bin0 + NUM_BINS].argmax(1)
        offset = 0
        bins = guess[is_bin].numpy()
        for e in chunk:
            k = len(e["joints"])
            mine = bins[offset:offset + 5 * k]
            offset += 5 * k
            xyz_bins = mine[2 * k:].reshape(k, 3)
            pred = np.stack([bins_to_metres(xyz_bins[:, a], *VOLUME[a]) for a in range(3)], axis=1)
            errors.extend(np.linalg.norm(pred - e["xyz"][e["joints"]], axis=1))
            uv = mine[:2 * k].reshape(k, 2) / (NUM_BINS - 1) * np.array(e["size"], dtype=float)
            errors_2d.extend(np.linalg.norm(uv - e["uv"], axis=1))
    model.train()
    return round(1000.0 * float(np.mean(errors)), 1), round(float(np.mean(errors_2d)), 1)


def optimizer_step(optimizer, loss, parameters):
    optimizer.zero_grad(set_to_none=True)  # AdamW then leaves parameters without gradients alone
    loss.backward()
    torch.nn.utils.clip_grad_norm_(parameters, 1.0)
    optimizer.step()


def save_checkpoint(path, model, cell_head, optimizer, step, trained_s, index, extra_index, vision_images=0):
    torch.save({"model": model.state_dict(), "cell_head": cell_head.state_dict(), "optimizer": optimizer.state_dict(),
                "step": step, "trained_s": trained_s, "index": index, "extra_index": extra_index,
                "vision_images": vision_images}, path + ".tmp")
    os.replace(path + ".tmp", path)


def learning_rate(fraction, peak, warmup=0.03, floor=0.05):
    if fraction < warmup:
        return peak * fraction / warmup
    progress = min(1.0, (fraction - warmup) / (1 - warmup))
    return peak * (floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * progress)))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="folder for checkpoints, log and the exported model")
    parser.add_argument("--minutes", type=float, default=100.0)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--lr", type=float, default=1.5e-3)
    parser.add_argument("--sigma", type=float, default=4.0, help="bin label smoothing, in bins")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--checkpoint-minutes", type=float, default=10.0)
    parser.add_argument("--cell-weight", type=float, default=1.0, help="weight of the joint-cell loss")
    parser.add_argument("--pointer-weight", type=float, default=0.5, help="weight of the decoder pointer loss")
    parser.add_argument("--value-weight", type=float, default=10.0, help="weight of the expected-bin loss")
    parser.add_argument("--vision-minutes", type=float, default=0.0,
                        help="first train the vision tower and joint-cell head alone for this long")
    parser.add_argument("--vision-batch", type=int, default=64)
    parser.add_argument("--vision-lr", type=float, default=1e-3)
    parser.add_argument("--facing-share", type=float, default=synth.FACING_SHARE,
                        help="share of the training chats' people yawed near the camera (the rest uniformly)")
    parser.add_argument("--vision-facing-share", type=float, default=synth.FACING_SHARE,
                        help="the same for the vision phase's images")
    parser.add_argument("--head-minutes", type=float, default=0.0,
                        help="the vision phase's first minutes train the joint-cell head alone")
    parser.add_argument("--init-from", help="start from the weights of an exported Hugging Face folder "
                        "(a fresh joint-cell head and optimizer)")
    parser.add_argument("--first-example", type=int, default=0,
                        help="first index of the chats and images drawn, to continue a run that left no checkpoint")
    parser.add_argument("--fresh-schedule", action="store_true",
                        help="on --resume, start a new warm-up and cosine over the remaining minutes")
    parser.add_argument("--extra-images", type=int, default=48,
                        help="images per step for the joint-cell head alone (vision tower only)")
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--export-only", action="store_true", help="export the checkpoint in --out and stop")
    args = parser.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    os.makedirs(args.out, exist_ok=True)
    hf_config = demo_hf_config()
    model = Qwen3VL(Qwen3VLConfig.from_hf_dict(hf_config))
    model.init_weights()
    bin0 = TOKENIZER.id("<0>")
    pad_id = TOKENIZER.id("<|endoftext|>")
    ordinal_bin_init(model, bin0, torch.Generator().manual_seed(args.seed))
    optimizer = torch.optim.AdamW(model.parameters(), lr=args.lr, betas=(0.9, 0.98), weight_decay=0.05)
    cell_head = JointCellHead(hf_config["text_config"]["hidden_size"])
    tap = VisionTap(model)

    ckpt_path = os.path.join(args.out, "checkpoint.pt")
    step, trained_s = 0, 0.0
    index = extra_index = vision_images = args.first_example
    if args.resume and (args.init_from or args.first_example):
        parser.error("--resume continues the checkpoint's weights and counters: drop --init-from and --first-example")
    if args.init_from:
        model.load_state_dict(load_hf(args.init_from).state_dict())
    if args.resume and os.path.exists(ckpt_path):
        state = torch.load(ckpt_path)
        model.load_state_dict(state["model"])
        if "cell_head" in state:
            optimizer.add_param_group({"params": list(cell_head.proj.parameters())})
            # Checkpoints before session 6 have no facing head (nor its optimizer group).
            has_facing = "facing.weight" in state["cell_head"]
            if has_facing:
                optimizer.add_param_group({"params": list(cell_head.facing.parameters())})
            cell_head.load_state_dict(state["cell_head"], strict=has_facing)
        optimizer.load_state_dict(state["optimizer"])
        step, trained_s, index = state["step"], state["trained_s"], state["index"]
        extra_index = state.get("extra_index", 0)
        # The first vision phase (session 3) kept no count; it used 21,632 images.
        vision_images = state.get("vision_images", 21_632 if "cell_head" in state else 0)
        print(f"resumed at step {step}, {trained_s / 60:.1f} min")
    if len(optimizer.param_groups) == 1:
        optimizer.add_param_group({"params": list(cell_head.proj.parameters())})
    if len(optimizer.param_groups) == 2:
        optimizer.add_param_group({"params": list(cell_head.facing.parameters())})
    if args.export_only:
        model.load_state_dict(torch.load(ckpt_path)["model"])
        export(model, hf_config, args.out)
        return

    use_linear_patch_embed(model)
    log = open(os.path.join(args.out, "train_log.jsonl"), "a")
    def save(images):  # reads step, trained_s, index and extra_index as they are at the call
        save_checkpoint(ckpt_path, model, cell_head, optimizer, step, trained_s, index, extra_index, images)

    if args.vision_minutes > 0:
        vision_images = train_vision(model, cell_head, optimizer, args, log, save, vision_images)
        save(vision_images)
    encoder = ChatEncoder(system_prompt="")
    val = [training_example(encoder, args.seed, "val", i) for i in range(48)]
    budget_s = args.minutes * 60
    schedule_start = trained_s if args.fresh_schedule else 0.0
    last_ckpt = time.time()
    losses, cell_losses, pointer_masses, value_losses = [], [], [], []
    for layer in POINTER_LAYERS:
        model.model.language_model.layers[layer].self_attn.keep_probs = True
    model.train()
    while trained_s < budget_s:
        t0 = time.time()
        examples = [training_example(encoder, args.seed, "train", index + i, args.facing_share)
                    for i in range(args.batch)]
        index += args.batch
        data_s = time.time() - t0
        lr = learning_rate((trained_s - schedule_start) / (budget_s - schedule_start), args.lr)
        for group in optimizer.param_groups:
            group["lr"] = lr
        batch = collate(examples, pad_id)
        answer_loss, logits, target = scored_loss(model, batch, bin0, args.sigma)
        value_loss = bin_value_loss(logits, target, bin0)
        cell_loss = cell_head.loss(tap.image_embeds, batch[5], batch[4], batch[7])
        point_loss, point_mass = pointer_loss(model, batch[6])
        if args.extra_images:
            extra = [vision_example(args.seed, extra_index + i) for i in range(args.extra_images)]
            extra_index += args.extra_images
            pixels, grids, cells, facing = collate_vision(extra)
            image_embeds, _ = model.model.visual(pixels, grids)
            cell_loss = cell_loss + cell_head.loss(image_embeds, cells, grids, facing)
        loss = (answer_loss + args.cell_weight * cell_loss + args.pointer_weight * point_loss
                + args.value_weight * value_loss)
        optimizer_step(optimizer, loss, list(model.parameters()) + list(cell_head.parameters()))
        step += 1
        losses.append(answer_loss.item())
        cell_losses.append(cell_loss.item())
        pointer_masses.append(point_mass)
        value_losses.append(value_loss.item())
        trained_s += time.time() - t0
        if step % 20 == 0:
            record = {"step": step, "minutes": round(trained_s / 60, 2), "loss": float(np.mean(losses)),
                      "cell_loss": round(float(np.mean(cell_losses)), 4),
                      "pointer_mass": np.round(np.mean(pointer_masses, axis=0), 3).tolist(),
                      "bin_error": round(1000 * float(np.mean(value_losses)), 1), "lr": lr,
                      "step_s": round(time.time() - t0, 2), "data_s": round(data_s, 2), "examples": index}
            losses, cell_losses, pointer_masses, value_losses = [], [], [], []
            if step % 200 == 0:
                record["val_3d_mm_teacher_forced"], record["val_2d_px_teacher_forced"] = \
                    teacher_forced_errors(model, val, pad_id, bin0)
            print(json.dumps(record), flush=True)
            log.write(json.dumps(record) + "\n")
            log.flush()
        if time.time() - last_ckpt > args.checkpoint_minutes * 60:
            save(vision_images)
            last_ckpt = time.time()

    save(vision_images)
    final = {"step": step, "minutes": round(trained_s / 60, 1), "examples": index}
    final["val_3d_mm_teacher_forced"], final["val_2d_px_teacher_forced"] = teacher_forced_errors(model, val, pad_id,
                                                                                               bin0)
    print(json.dumps(final))
    log.write(json.dumps(final) + "\n")
    export(model, hf_config, args.out)


def export(model, hf_config, out):
    """The Hugging Face folder out/hf, weights in bfloat16 like the released checkpoints: the
    f32, q8 and q4 .taihri files are all converted from these exact values."""
    tokenizer_path = os.path.join(out, "tokenizer.json")
    with open(tokenizer_path, "w", encoding="utf-8") as f:
        json.dump(build_tokenizer_json(), f, ensure_ascii=False)
    pad_id = TOKENIZER.id("<|endoftext|>")
    generation = {"bos_token_id": pad_id, "eos_token_id": [TOKENIZER.id("<|im_end|>"), pad_id],
                  "pad_token_id": pad_id, "repetition_penalty": 1.0, "max_new_tokens": 512}
    export_hf(model, hf_config, os.path.join(out, "hf"), tokenizer_path, PREPROCESSOR, generation_dict=generation,
              extra_config={"taihri_task": task_config()}, dtype="bfloat16")
    print(f"exported {os.path.join(out, 'hf')}")

if __name__ == "__main__":
    main()
