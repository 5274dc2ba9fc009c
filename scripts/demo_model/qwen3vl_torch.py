"""From-scratch PyTorch Qwen3-VL (Qwen3VLForConditionalGeneration forward pass), float32.

Parameter names equal the Hugging Face checkpoint's (`model.visual.*`, `model.language_model.*`,
`lm_head.weight` only when the embeddings are not tied), so `state_dict()` loads/exports HF weights as is.
Written against transformers' `models/qwen3_vl/modeling_qwen3_vl.py` (v4.57); each component names the
step it mirrors. Works with torch 1.13 (no scaled_dot_product_attention).

Batching: B sequences padded on the right (attention_mask 1 = token, 0 = pad), each with one image (or
several, in order); `pixel_values` holds all images' patch rows concatenated in batch order.
"""

from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import torch
import torch.nn as nn
import torch.nn.functional as F

# ---------------------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------------------


@dataclass
class VisionConfig:
    depth: int
    hidden_size: int
    num_heads: int
    intermediate_size: int
    out_hidden_size: int
    num_position_embeddings: int
    deepstack_visual_indexes: List[int]
    patch_size: int = 16
    temporal_patch_size: int = 2
    spatial_merge_size: int = 2
    in_channels: int = 3
    hidden_act: str = "gelu_pytorch_tanh"
    initializer_range: float = 0.02


@dataclass
class TextConfig:
    hidden_size: int
    num_hidden_layers: int
    num_attention_heads: int
    num_key_value_heads: int
    head_dim: int
    intermediate_size: int
    vocab_size: int
    rope_theta: float
    mrope_section: List[int]
    rms_norm_eps: float = 1e-6
    attention_bias: bool = False
    hidden_act: str = "silu"
    max_position_embeddings: int = 262144
    bos_token_id: int = 151643
    eos_token_id: int = 151645
    initializer_range: float = 0.02


@dataclass
class Qwen3VLConfig:
    text: TextConfig
    vision: VisionConfig
    tie_word_embeddings: bool = True
    image_token_id: int = 151655
    video_token_id: int = 151656
    vision_start_token_id: int = 151652
    vision_end_token_id: int = 151653
    transformers_version: str = "4.57.0.dev0"
    extra: dict = field(default_factory=dict)  # top-level keys this class does not interpret (kept on export)

    _TOP_KEYS = ("architectures", "model_type", "text_config", "vision_config", "tie_word_embeddings",
                 "image_token_id", "video_token_id", "vision_start_token_id", "vision_end_token_id",
                 "transformers_version")

    @classmethod
    def from_hf_dict(cls, d: dict) -> "Qwen3VLConfig":
        t, v = d["text_config"], d["vision_config"]
        rope = t.get("rope_parameters") or t.get("rope_scaling") or {}
        if rope.get("rope_type", "default") != "default" or not rope.get("mrope_interleaved", True):
            raise ValueError("only default-type interleaved MRoPE is supported")
        if t.get("hidden_act", "silu") != "silu" or v.get("hidden_act", "gelu_pytorch_tanh") != "gelu_pytorch_tanh":
            raise ValueError("only silu (text) and gelu_pytorch_tanh (vision) activations are supported")
        text = TextConfig(
            hidden_size=t["hidden_size"],
            num_hidden_layers=t["num_hidden_layers"],
            num_attention_heads=t["num_attention_heads"],
            num_key_value_heads=t.get("num_key_value_heads", t["num_attention_heads"]),
            head_dim=t.get("head_dim") or t["hidden_size"] // t["num_attention_heads"],
            intermediate_size=t["intermediate_size"],
            vocab_size=t["vocab_size"],
            rope_theta=float(rope.get("rope_theta", t.get("rope_theta", 5e6))),
            mrope_section=list(rope.get("mrope_section", [24, 20, 20])),
            rms_norm_eps=t.get("rms_norm_eps", 1e-6),
            attention_bias=t.get("attention_bias", False),
            max_position_embeddings=t.get("max_position_embeddings", 262144),
            bos_token_id=t.get("bos_token_id", 151643),
            eos_token_id=t.get("eos_token_id", 151645),
            initializer_range=t.get("initializer_range", 0.02),
        )
        vision = VisionConfig(
            depth=v["depth"],
            hidden_size=v["hidden_size"],
            num_heads=v["num_heads"],
            intermediate_size=v["intermediate_size"],
            out_hidden_size=v["out_hidden_size"],
            num_position_embeddings=v["num_position_embeddings"],
            deepstack_visual_indexes=list(v["deepstack_visual_indexes"]),
            patch_size=v.get("patch_size", 16),
            temporal_patch_size=v.get("temporal_patch_size", 2),
            spatial_merge_size=v.get("spatial_merge_size", 2),
            in_channels=v.get("in_channels", 3),
            initializer_range=v.get("initializer_range", 0.02),
        )
        return cls(
            text=text,
            vision=vision,
            tie_word_embeddings=d.get("tie_word_embeddings", t.get("tie_word_embeddings", True)),
            image_token_id=d.get("image_token_id", 151655),
            video_token_id=d.get("video_token_id", 151656),
            vision_start_token_id=d.get("vision_start_token_id", 151652),
            vision_end_token_id=d.get("vision_end_token_id", 151653),
            transformers_version=d.get("transformers_version", "4.57.0.dev0"),
            extra={k: val for k, val in d.items() if k not in cls._TOP_KEYS},
        )

    def to_hf_dict(self) -> dict:
        """config.json in transformers 4.57's qwen3_vl layout (same keys as the golden fixture's)."""
        t, v = self.text, self.vision
        return {
            "architectures": ["Qwen3VLForConditionalGeneration"],
            "image_token_id": self.image_token_id,
            "model_type": "qwen3_vl",
            "text_config": {
                "attention_bias": t.attention_bias,
                "attention_dropout": 0.0,
                "bos_token_id": t.bos_token_id,
                "eos_token_id": t.eos_token_id,
                "head_dim": t.head_dim,
                "hidden_act": t.hidden_act,
                "hidden_size": t.hidden_size,
                "initializer_range": t.initializer_range,
                "intermediate_size": t.intermediate_size,
                "max_position_embeddings": t.max_position_embeddings,
                "model_type": "qwen3_vl_text",
                "num_attention_heads": t.num_attention_heads,
                "num_hidden_layers": t.num_hidden_layers,
                "num_key_value_heads": t.num_key_value_heads,
                "rms_norm_eps": t.rms_norm_eps,
                "rope_scaling": {"mrope_interleaved": True, "mrope_section": list(t.mrope_section),
                                 "rope_type": "default"},
                "rope_theta": t.rope_theta,
                "tie_word_embeddings": self.tie_word_embeddings,
                "use_cache": True,
                "vocab_size": t.vocab_size,
            },
            "tie_word_embeddings": self.tie_word_embeddings,
            "transformers_version": self.transformers_version,
            "video_token_id": self.video_token_id,
            "vision_config": {
                "deepstack_visual_indexes": list(v.deepstack_visual_indexes),
                "depth": v.depth,
                "hidden_act": v.hidden_act,
                "hidden_size": v.hidden_size,
                "in_channels": v.in_channels,
                "initializer_range": v.initializer_range,
                "intermediate_size": v.intermediate_size,
                "model_type": "qwen3_vl",
                "num_heads": v.num_heads,
                "num_position_embeddings": v.num_position_embeddings,
                "out_hidden_size": v.out_hidden_size,
                "patch_size": v.patch_size,
                "spatial_merge_size": v.spatial_merge_size,
                "temporal_patch_size": v.temporal_patch_size,
            },
            "vision_end_token_id": self.vision_end_token_id,
            "vision_start_token_id": self.vision_start_token_id,
            **self.extra,
        }


# ---------------------------------------------------------------------------------------------------------
# Shared helpers
# ---------------------------------------------------------------------------------------------------------


def rotate_half(x: torch.Tensor) -> torch.Tensor:
    # rotate_half: (x1, x2) -> (-x2, x1) over the two halves of the last dim
    x1, x2 = x.chunk(2, dim=-1)
    return torch.cat((-x2, x1), dim=-1)


def to_merge_order(x: torch.Tensor, t: int, h: int, w: int, merge: int) -> torch.Tensor:
    """Raster rows (t, h, w) -> merge-block rows (t, h/m, w/m, h%m, w%m), as the processor lays out patches."""
    return (x.reshape(t, h // merge, merge, w // merge, merge, -1)
            .permute(0, 1, 3, 2, 4, 5)
            .reshape(t * h * w, *x.shape[1:]))


def _runs(values: Sequence[int]) -> List[Tuple[int, int]]:
    """Consecutive equal values as (value, count) pairs."""
    runs: List[Tuple[int, int]] = []
    for v in values:
        if runs and runs[-1][0] == v:
            runs[-1] = (v, runs[-1][1] + 1)
        else:
            runs.append((v, 1))
    return runs


def grid_list(grid_thw) -> List[Tuple[int, int, int]]:
    return [tuple(int(x) for x in row) for row in torch.as_tensor(grid_thw).reshape(-1, 3).tolist()]


# ---------------------------------------------------------------------------------------------------------
# Vision tower (Qwen3VLVisionModel)
# ---------------------------------------------------------------------------------------------------------


class VisionPatchEmbed(nn.Module):
    # Qwen3VLVisionPatchEmbed: each 1536-row viewed as (c, tp, py, px) through a Conv3d with
    # kernel = stride = (2, 16, 16) (bit-equal to HF on CPU, and faster here than the equivalent Linear)
    def __init__(self, cfg: VisionConfig):
        super().__init__()
        self.kernel = (cfg.in_channels, cfg.temporal_patch_size, cfg.patch_size, cfg.patch_size)
        self.proj = nn.Conv3d(cfg.in_channels, cfg.hidden_size, kernel_size=self.kernel[1:], stride=self.kernel[1:])

    def forward(self, pixel_values: torch.Tensor) -> torch.Tensor:
        x = pixel_values.to(self.proj.weight.dtype).reshape(-1, *self.kernel)
        return self.proj(x).reshape(x.shape[0], -1)


class VisionMLP(nn.Module):
    # Qwen3VLVisionMLP: linear_fc1 -> gelu_pytorch_tanh -> linear_fc2 (with biases)
    def __init__(self, cfg: VisionConfig):
        super().__init__()
        self.linear_fc1 = nn.Linear(cfg.hidden_size, cfg.intermediate_size)
        self.linear_fc2 = nn.Linear(cfg.intermediate_size, cfg.hidden_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear_fc2(F.gelu(self.linear_fc1(x), approximate="tanh"))


class VisionAttention(nn.Module):
    # Qwen3VLVisionAttention: fused qkv, rotary in float32, full (non-causal) attention within each image
    # (the cu_seqlens chunks), eager softmax, proj.
    def __init__(self, cfg: VisionConfig):
        super().__init__()
        self.num_heads = cfg.num_heads
        self.head_dim = cfg.hidden_size // cfg.num_heads
        self.qkv = nn.Linear(cfg.hidden_size, 3 * cfg.hidden_size)
        self.proj = nn.Linear(cfg.hidden_size, cfg.hidden_size)

    def forward(self, x: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor, seq_lens: List[int]) -> torch.Tensor:
        n = x.shape[0]
        q, k, v = self.qkv(x).reshape(n, 3, self.num_heads, self.head_dim).unbind(1)  # each [n, heads, hd]
        q = q * cos + rotate_half(q) * sin
        k = k * cos + rotate_half(k) * sin
        scale = self.head_dim ** -0.5
        outs = []
        # Images of equal size run as one batched matmul; order is kept so rows line up with the input.
        start = 0
        for size, count in _runs(seq_lens):
            end = start + size * count
            qs, ks, vs = (t[start:end].reshape(count, size, self.num_heads, self.head_dim).transpose(1, 2)
                          for t in (q, k, v))
            attn = torch.softmax(torch.matmul(qs, ks.transpose(-1, -2)) * scale, dim=-1)
            outs.append(torch.matmul(attn, vs).transpose(1, 2).reshape(size * count, -1))
            start = end
        return self.proj(torch.cat(outs, dim=0))


class VisionBlock(nn.Module):
    # Qwen3VLVisionBlock: pre-LN residual attention + MLP, LayerNorm eps 1e-6
    def __init__(self, cfg: VisionConfig):
        super().__init__()
        self.norm1 = nn.LayerNorm(cfg.hidden_size, eps=1e-6)
        self.norm2 = nn.LayerNorm(cfg.hidden_size, eps=1e-6)
        self.attn = VisionAttention(cfg)
        self.mlp = VisionMLP(cfg)

    def forward(self, x, cos, sin, seq_lens):
        x = x + self.attn(self.norm1(x), cos, sin, seq_lens)
        return x + self.mlp(self.norm2(x))


class VisionPatchMerger(nn.Module):
    # Qwen3VLVisionPatchMerger: LayerNorm (per patch, or after the 2x2 concat when postshuffle) ->
    # view 4 patches as one row -> linear_fc1 -> exact GELU -> linear_fc2
    def __init__(self, cfg: VisionConfig, use_postshuffle_norm: bool):
        super().__init__()
        self.merged = cfg.hidden_size * cfg.spatial_merge_size ** 2
        self.use_postshuffle_norm = use_postshuffle_norm
        self.norm = nn.LayerNorm(self.merged if use_postshuffle_norm else cfg.hidden_size, eps=1e-6)
        self.linear_fc1 = nn.Linear(self.merged, self.merged)
        self.linear_fc2 = nn.Linear(self.merged, cfg.out_hidden_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.norm(x.reshape(-1, self.merged) if self.use_postshuffle_norm else x).reshape(-1, self.merged)
        return self.linear_fc2(F.gelu(self.linear_fc1(x)))


class VisionModel(nn.Module):
    def __init__(self, cfg: VisionConfig):
        super().__init__()
        self.cfg = cfg
        self.patch_embed = VisionPatchEmbed(cfg)
        self.pos_embed = nn.Embedding(cfg.num_position_embeddings, cfg.hidden_size)
        self.num_grid_per_side = int(cfg.num_position_embeddings ** 0.5)
        self.blocks = nn.ModuleList([VisionBlock(cfg) for _ in range(cfg.depth)])
        self.merger = VisionPatchMerger(cfg, use_postshuffle_norm=False)
        self.deepstack_merger_list = nn.ModuleList(
            [VisionPatchMerger(cfg, use_postshuffle_norm=True) for _ in cfg.deepstack_visual_indexes])

    def pos_embeds(self, grids: List[Tuple[int, int, int]]) -> torch.Tensor:
        # fast_pos_embed_interpolate: bilinear (align_corners=True) sampling of the learned side x side grid
        # at linspace(0, side-1, h) x linspace(0, side-1, w), four weighted taps summed in order, tiled over t,
        # then reordered into merge-block order.
        side = self.num_grid_per_side
        weight = self.pos_embed.weight
        out = []
        for t, h, w in grids:
            hs, ws = torch.linspace(0, side - 1, h), torch.linspace(0, side - 1, w)
            h0, w0 = hs.int(), ws.int()
            h1, w1 = (h0 + 1).clip(max=side - 1), (w0 + 1).clip(max=side - 1)
            dh, dw = (hs - h0)[:, None], (ws - w0)[None, :]
            taps = ((h0[:, None] * side + w0[None, :], (1 - dh) * (1 - dw)),
                    (h0[:, None] * side + w1[None, :], (1 - dh) * dw),
                    (h1[:, None] * side + w0[None, :], dh * (1 - dw)),
                    (h1[:, None] * side + w1[None, :], dh * dw))
            pe = None
            for idx, wt in taps:
                term = F.embedding(idx.reshape(-1).long(), weight) * wt.reshape(-1, 1).to(weight.dtype)
                pe = term if pe is None else pe + term
            out.append(to_merge_order(pe.repeat(t, 1), t, h, w, self.cfg.spatial_merge_size))
        return torch.cat(out, dim=0)

    def rotary_freqs(self, grids: List[Tuple[int, int, int]]) -> torch.Tensor:
        # rot_pos_emb: per patch (merge-block order) the angles row * inv_freq | col * inv_freq,
        # inv_freq = 1 / 10000^(2k / (head_dim/2)); returns [patches, head_dim/2]
        dim = (self.cfg.hidden_size // self.cfg.num_heads) // 2
        inv_freq = 1.0 / (10000.0 ** (torch.arange(0, dim, 2, dtype=torch.float) / dim))
        max_hw = max(max(h, w) for _, h, w in grids)
        table = torch.outer(torch.arange(max_hw, dtype=torch.float), inv_freq)
        coords = []
        for t, h, w in grids:
            rc = torch.stack(torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij"), dim=-1).reshape(h * w, 2)
            coords.append(to_merge_order(rc.repeat(t, 1), t, h, w, self.cfg.spatial_merge_size))
        return table[torch.cat(coords, dim=0)].flatten(1)

    def forward(self, pixel_values: torch.Tensor, grid_thw) -> Tuple[torch.Tensor, List[torch.Tensor]]:
        # Qwen3VLVisionModel.forward: patch embed + pos embed, blocks with 2D rotary, DeepStack taps after
        # the blocks in deepstack_visual_indexes, final 2x2 merger.
        grids = grid_list(grid_thw)
        x = self.patch_embed(pixel_values) + self.pos_embeds(grids)
        freqs = self.rotary_freqs(grids)
        emb = torch.cat((freqs, freqs), dim=-1)[:, None, :]  # [patches, 1, head_dim], broadcast over heads
        cos, sin = emb.cos(), emb.sin()
        seq_lens = [h * w for t, h, w in grids for _ in range(t)]
        deepstack = []
        for i, block in enumerate(self.blocks):
            x = block(x, cos, sin, seq_lens)
            if i in self.cfg.deepstack_visual_indexes:
                deepstack.append(self.deepstack_merger_list[self.cfg.deepstack_visual_indexes.index(i)](x))
        return self.merger(x), deepstack


# ---------------------------------------------------------------------------------------------------------
# Text decoder (Qwen3VLTextModel)
# ---------------------------------------------------------------------------------------------------------


class RMSNorm(nn.Module):
    # Qwen3VLTextRMSNorm: x * rsqrt(mean(x^2) + eps) in float32, then * weight
    def __init__(self, size: int, eps: float):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(size))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        dtype = x.dtype
        x = x.float()
        x = x * torch.rsqrt(x.pow(2).mean(-1, keepdim=True) + self.eps)
        return self.weight * x.to(dtype)


class TextRotary(nn.Module):
    # Qwen3VLTextRotaryEmbedding + apply_interleaved_mrope: angles pos_axis * inv_freq per frequency, with the
    # axis interleaved T,H,W,T,H,W,... over 3 * mrope_section[1..2] frequencies and T for the rest.
    def __init__(self, cfg: TextConfig):
        super().__init__()
        self.head_dim = cfg.head_dim
        self.theta = cfg.rope_theta
        self.mrope_section = list(cfg.mrope_section)

    def forward(self, position_ids: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """position_ids [3, B, L] -> (cos, sin), each [B, L, head_dim] float32."""
        inv_freq = 1.0 / (self.theta ** (torch.arange(0, self.head_dim, 2, dtype=torch.int64).float() / self.head_dim))
        freqs = position_ids.float()[..., None] * inv_freq  # [3, B, L, head_dim/2]
        mixed = freqs[0].clone()
        for axis, offset in ((1, 1), (2, 2)):
            sl = slice(offset, self.mrope_section[axis] * 3, 3)
            mixed[..., sl] = freqs[axis, ..., sl]
        emb = torch.cat((mixed, mixed), dim=-1)
        return emb.cos(), emb.sin()


class TextAttention(nn.Module):
    # Qwen3VLTextAttention: q/k/v projections, per-head q_norm/k_norm before RoPE, GQA (repeat_kv),
    # eager softmax(q k^T * scale + mask), o_proj
    def __init__(self, cfg: TextConfig):
        super().__init__()
        self.num_heads, self.num_kv_heads = cfg.num_attention_heads, cfg.num_key_value_heads
        self.head_dim = cfg.head_dim
        bias = cfg.attention_bias
        self.q_proj = nn.Linear(cfg.hidden_size, self.num_heads * self.head_dim, bias=bias)
        self.k_proj = nn.Linear(cfg.hidden_size, self.num_kv_heads * self.head_dim, bias=bias)
        self.v_proj = nn.Linear(cfg.hidden_size, self.num_kv_heads * self.head_dim, bias=bias)
        self.o_proj = nn.Linear(self.num_heads * self.head_dim, cfg.hidden_size, bias=bias)
        self.q_norm = RMSNorm(self.head_dim, cfg.rms_norm_eps)
        self.k_norm = RMSNorm(self.head_dim, cfg.rms_norm_eps)
        # Training can supervise where a head looks (train.py's pointer loss): set keep_probs.
        self.keep_probs = False
        self.probs = None

    def forward(self, x, cos, sin, mask):
        b, l, _ = x.shape
        q = self.q_norm(self.q_proj(x).view(b, l, -1, self.head_dim)).transpose(1, 2)  # [B, H, L, hd]
        k = self.k_norm(self.k_proj(x).view(b, l, -1, self.head_dim)).transpose(1, 2)
        v = self.v_proj(x).view(b, l, -1, self.head_dim).transpose(1, 2)
        cos, sin = cos[:, None], sin[:, None]
        q = q * cos + rotate_half(q) * sin
        k = k * cos + rotate_half(k) * sin
        rep = self.num_heads // self.num_kv_heads
        k = k.repeat_interleave(rep, dim=1)
        v = v.repeat_interleave(rep, dim=1)
        scores = torch.matmul(q, k.transpose(-1, -2)) * self.head_dim ** -0.5 + mask
        probs = torch.softmax(scores, dim=-1, dtype=torch.float32).to(q.dtype)
        if self.keep_probs:
            self.probs = probs
        out = torch.matmul(probs, v)
        return self.o_proj(out.transpose(1, 2).reshape(b, l, -1))


class TextMLP(nn.Module):
    # Qwen3VLTextMLP: down_proj(silu(gate_proj(x)) * up_proj(x)), no biases
    def __init__(self, cfg: TextConfig):
        super().__init__()
        self.gate_proj = nn.Linear(cfg.hidden_size, cfg.intermediate_size, bias=False)
        self.up_proj = nn.Linear(cfg.hidden_size, cfg.intermediate_size, bias=False)
        self.down_proj = nn.Linear(cfg.intermediate_size, cfg.hidden_size, bias=False)

    def forward(self, x):
        return self.down_proj(F.silu(self.gate_proj(x)) * self.up_proj(x))


class TextDecoderLayer(nn.Module):
    # Qwen3VLTextDecoderLayer: h += attn(RMSNorm(h)); h += mlp(RMSNorm(h))
    def __init__(self, cfg: TextConfig):
        super().__init__()
        self.self_attn = TextAttention(cfg)
        self.mlp = TextMLP(cfg)
        self.input_layernorm = RMSNorm(cfg.hidden_size, cfg.rms_norm_eps)
        self.post_attention_layernorm = RMSNorm(cfg.hidden_size, cfg.rms_norm_eps)

    def forward(self, x, cos, sin, mask):
        x = x + self.self_attn(self.input_layernorm(x), cos, sin, mask)
        return x + self.mlp(self.post_attention_layernorm(x))


class TextModel(nn.Module):
    def __init__(self, cfg: TextConfig):
        super().__init__()
        self.embed_tokens = nn.Embedding(cfg.vocab_size, cfg.hidden_size)
        self.layers = nn.ModuleList([TextDecoderLayer(cfg) for _ in range(cfg.num_hidden_layers)])
        self.norm = RMSNorm(cfg.hidden_size, cfg.rms_norm_eps)
        self.rotary_emb = TextRotary(cfg)

    def forward(self, inputs_embeds, attention_mask, position_ids, image_mask=None, deepstack=()):
        # Qwen3VLTextModel.forward: causal + padding mask, shared MRoPE cos/sin, decoder layers with the
        # DeepStack feature j added at the image positions after layer j (_deepstack_process), final norm.
        b, l, _ = inputs_embeds.shape
        causal = torch.ones(l, l, dtype=torch.bool, device=inputs_embeds.device).tril()
        allowed = causal[None] & attention_mask.bool()[:, None, :]  # [B, query, key]
        mask = torch.zeros(b, 1, l, l, dtype=inputs_embeds.dtype, device=inputs_embeds.device)
        mask = mask.masked_fill(~allowed[:, None], torch.finfo(inputs_embeds.dtype).min)
        cos, sin = self.rotary_emb(position_ids)
        h = inputs_embeds
        for i, layer in enumerate(self.layers):
            h = layer(h, cos, sin, mask)
            if i < len(deepstack):
                h = h.index_put((image_mask,), deepstack[i].to(h.dtype), accumulate=True)
        return self.norm(h)


# ---------------------------------------------------------------------------------------------------------
# 3-D position ids (Qwen3VLModel.get_rope_index), images only
# ---------------------------------------------------------------------------------------------------------


def get_rope_index(input_ids: torch.Tensor, image_grid_thw=None, attention_mask: Optional[torch.Tensor] = None,
                   image_token_id: int = 151655, vision_start_token_id: int = 151652,
                   spatial_merge_size: int = 2) -> Tuple[torch.Tensor, torch.Tensor]:
    """(position_ids [3, B, L] int64, rope_deltas [B, 1]) exactly as transformers' get_rope_index for images.

    Per sequence (pad positions dropped): text runs get t = h = w = running index; an image of merged grid
    (gh, gw) starting at s gets (s, s + row, s + col); text after it resumes at max + 1. Pad positions get 1.
    rope_delta = max position + 1 - padded length. Images are taken from image_grid_thw in batch order.
    """
    b, l = input_ids.shape
    if attention_mask is None:
        attention_mask = torch.ones_like(input_ids)
    if image_grid_thw is None:
        # text only: positions = cumsum(mask) - 1, pads get 1
        pos = attention_mask.long().cumsum(-1) - 1
        pos = pos.masked_fill(attention_mask == 0, 1)
        deltas = pos.max(-1, keepdim=True)[0] + 1 - l
        return pos[None].expand(3, b, l).clone(), deltas
    grids = grid_list(image_grid_thw)
    position_ids = torch.ones(3, b, l, dtype=torch.long)
    deltas = []
    image_index = 0
    for i in range(b):
        keep = attention_mask[i].bool()
        tokens = input_ids[i][keep].tolist()
        n_images = sum(1 for j in range(len(tokens) - 1)
                       if tokens[j] == vision_start_token_id and tokens[j + 1] == image_token_id)
        parts = []
        st = 0
        next_pos = 0
        for _ in range(n_images):
            ed = tokens.index(image_token_id, st)
            t, h, w = grids[image_index]
            image_index += 1
            gh, gw = h // spatial_merge_size, w // spatial_merge_size
            text_len = ed - st
            parts.append(torch.arange(text_len).expand(3, -1) + next_pos)
            tt = torch.arange(t).view(-1, 1).expand(-1, gh * gw).reshape(-1)
            hh = torch.arange(gh).view(1, -1, 1).expand(t, -1, gw).reshape(-1)
            ww = torch.arange(gw).view(1, 1, -1).expand(t, gh, -1).reshape(-1)
            parts.append(torch.stack([tt, hh, ww]) + next_pos + text_len)
            next_pos = int(parts[-1].max()) + 1
            st = ed + t * gh * gw
        if st < len(tokens):
            parts.append(torch.arange(len(tokens) - st).expand(3, -1) + next_pos)
        positions = torch.cat(parts, dim=1)
        position_ids[:, i, keep] = positions
        deltas.append(int(positions.max()) + 1 - l)
    return position_ids.to(input_ids.device), torch.tensor(deltas, device=input_ids.device).unsqueeze(1)


# ---------------------------------------------------------------------------------------------------------
# Full model (Qwen3VLForConditionalGeneration)
# ---------------------------------------------------------------------------------------------------------


class _Qwen3VLModel(nn.Module):
    # Qwen3VLModel: the `model.` prefix holding `visual` and `language_model`
    def __init__(self, cfg: Qwen3VLConfig):
        super().__init__()
        self.visual = VisionModel(cfg.vision)
        self.language_model = TextModel(cfg.text)


class Qwen3VL(nn.Module):
    def __init__(self, config: Qwen3VLConfig):
        super().__init__()
        self.config = config
        self.model = _Qwen3VLModel(config)
        if not config.tie_word_embeddings:
            self.lm_head = nn.Linear(config.text.hidden_size, config.text.vocab_size, bias=False)

    def get_input_embeddings(self) -> nn.Embedding:
        return self.model.language_model.embed_tokens

    @property
    def lm_head_weight(self) -> torch.Tensor:
        if self.config.tie_word_embeddings:
            return self.model.language_model.embed_tokens.weight
        return self.lm_head.weight

    def compute_logits(self, hidden: torch.Tensor) -> torch.Tensor:
        """lm_head on (a selection of) final hidden states."""
        return F.linear(hidden, self.lm_head_weight)

    def get_rope_index(self, input_ids, image_grid_thw=None, attention_mask=None):
        return get_rope_index(input_ids, image_grid_thw, attention_mask, self.config.image_token_id,
                              self.config.vision_start_token_id, self.config.vision.spatial_merge_size)

    @torch.no_grad()
    def init_weights(self):
        """transformers' _init_weights: Linear/Conv/Embedding ~ N(0, initializer_range), zero biases, norms 1/0."""
        for part, std in ((self.model.visual, self.config.vision.initializer_range),
                          (self.model.language_model, self.config.text.initializer_range),
                          (getattr(self, "lm_head", None), self.config.text.initializer_range)):
            if part is None:
                continue
            for m in part.modules():
                if isinstance(m, (nn.Linear, nn.Conv3d, nn.Embedding)):
                    m.weight.normal_(0.0, std)
                    if getattr(m, "bias", None) is not None:
                        m.bias.zero_()
                elif isinstance(m, nn.LayerNorm):
                    m.weight.fill_(1.0)
                    m.bias.zero_()
                elif isinstance(m, RMSNorm):
                    m.weight.fill_(1.0)

    def forward(self, input_ids: torch.Tensor, attention_mask: Optional[torch.Tensor] = None,
                pixel_values: Optional[torch.Tensor] = None, image_grid_thw=None,
                position_ids: Optional[torch.Tensor] = None, return_hidden: bool = False) -> torch.Tensor:
        """input_ids [B, L] (right-padded), attention_mask [B, L] (1 = token), pixel_values [sum patches, 1536],
        image_grid_thw [n_images, 3]. Returns logits [B, L, V], or the final hidden states [B, L, D] with
        return_hidden=True (then apply compute_logits to the rows you need).
        """
        # Qwen3VLModel.forward: token embeddings with the merged image embeddings scattered into the
        # <|image_pad|> positions (masked_scatter), get_rope_index positions, then the text decoder.
        if attention_mask is None:
            attention_mask = torch.ones_like(input_ids)
        lm = self.model.language_model
        embeds = lm.embed_tokens(input_ids)
        image_mask = input_ids == self.config.image_token_id
        deepstack: List[torch.Tensor] = []
        if pixel_values is not None:
            image_embeds, deepstack = self.model.visual(pixel_values, image_grid_thw)
            if int(image_mask.sum()) != image_embeds.shape[0]:
                raise ValueError(f"image tokens ({int(image_mask.sum())}) and image features "
                                 f"({image_embeds.shape[0]}) do not match")
            embeds = embeds.index_put((image_mask,), image_embeds.to(embeds.dtype))
        if position_ids is None:
            position_ids, _ = self.get_rope_index(input_ids, image_grid_thw if pixel_values is not None else None,
                                                  attention_mask)
        hidden = lm(embeds, attention_mask, position_ids, image_mask, deepstack)
        return hidden if return_hidden else self.compute_logits(hidden)
