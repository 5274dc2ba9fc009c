"""Writes the demo model's tokenizer.json: a byte-level BPE with no merges (one token per byte)
plus TAIHRI's added tokens, so every prompt byte is a token and every keypoint name, marker and
coordinate bin of an answer is exactly one token.

Ids: 0..255 the bytes (GPT-2 byte-to-unicode alphabet, in byte order), then Qwen3-VL's chat and
vision specials, the keypoint markers, the 22 joints and <0>..<999>, with the same spellings as
Qwen3 / ../shared/tokenizer/tokenizer_taihri.json, so the C++ runtime reads it like the real one.
"""
import argparse
import json
import unicodedata

from synth import JOINT_NAMES

QWEN_SPECIALS = [
    "<|endoftext|>", "<|im_start|>", "<|im_end|>", "<|object_ref_start|>", "<|object_ref_end|>",
    "<|box_start|>", "<|box_end|>", "<|quad_start|>", "<|quad_end|>", "<|vision_start|>",
    "<|vision_end|>", "<|vision_pad|>", "<|image_pad|>", "<|video_pad|>",
]
KEYPOINT_MARKERS = ["<|kpt2d_start|>", "<|kpt2d_end|>", "<|kpt3d_start|>", "<|kpt3d_end|>"]
NUM_BINS = 1000

# Qwen2/Qwen3's pre-tokenizer split, kept so text is cut into the same words as the real model.
QWEN_SPLIT = (r"(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\r\n\p{L}\p{N}]?\p{L}+|\p{N}| ?[^\s\p{L}\p{N}]+[\r\n]*"
              r"|\s*[\r\n]+|\s+(?!\S)|\s+")


def byte_alphabet():
    """GPT-2's reversible byte -> printable character map (the ByteLevel pre-tokenizer's)."""
    printable = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + \
        list(range(ord("®"), ord("ÿ") + 1))
    chars = {}
    extra = 0
    for b in range(256):
        if b in printable:
            chars[b] = chr(b)
        else:
            chars[b] = chr(256 + extra)
            extra += 1
    return chars


def added_token_names():
    joints = [f"<|{name}|>" for name in JOINT_NAMES]
    bins = [f"<{n}>" for n in range(NUM_BINS)]
    return QWEN_SPECIALS + KEYPOINT_MARKERS + joints + bins


def build():
    alphabet = byte_alphabet()
    vocab = {alphabet[b]: b for b in range(256)}
    added = []
    for i, content in enumerate(added_token_names()):
        special = not (content.startswith("<") and content[1:-1].isdigit())
        added.append({"id": 256 + i, "content": content, "single_word": False, "lstrip": False,
                      "rstrip": False, "normalized": False, "special": special})
    byte_level = {"type": "ByteLevel", "add_prefix_space": False, "trim_offsets": False, "use_regex": False}
    return {
        "version": "1.0",
        "truncation": None,
        "padding": None,
        "added_tokens": added,
        "normalizer": {"type": "NFC"},
        "pre_tokenizer": {"type": "Sequence", "pretokenizers": [
            {"type": "Split", "pattern": {"Regex": QWEN_SPLIT}, "behavior": "Isolated", "invert": False},
            byte_level]},
        "post_processor": byte_level,
        "decoder": byte_level,
        "model": {"type": "BPE", "dropout": None, "unk_token": None, "continuing_subword_prefix": "",
                  "end_of_word_suffix": "", "fuse_unk": False, "byte_fallback": False,
                  "ignore_merges": False, "vocab": vocab, "merges": []},
    }


class ByteTokenizer:
    """Python twin of the C++ tokenizer for this vocabulary: added tokens matched first, the rest
    one id per UTF-8 byte (no merges exist, so the pre-tokenizer split cannot change the ids)."""

    def __init__(self):
        names = added_token_names()
        self.added = {name: 256 + i for i, name in enumerate(names)}
        self.by_id = {i: name for name, i in self.added.items()}
        self.vocab_size = 256 + len(names)
        # Longest first, so "<|im_start|>" never loses to a shorter prefix.
        self._ordered = sorted(self.added, key=len, reverse=True)

    def encode(self, text):
        text = unicodedata.normalize("NFC", text)
        ids = []
        i = 0
        while i < len(text):
            if text[i] == "<":
                hit = next((t for t in self._ordered if text.startswith(t, i)), None)
                if hit:
                    ids.append(self.added[hit])
                    i += len(hit)
                    continue
            ids.extend(text[i].encode("utf-8"))
            i += 1
        return ids

    def decode(self, ids):
        out = bytearray()
        for i in ids:
            out += self.by_id[i].encode("utf-8") if i >= 256 else bytes([i])
        return out.decode("utf-8", errors="replace")

    def id(self, token):
        return self.added[token]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(build(), f, ensure_ascii=False, indent=1)
    print(f"wrote {args.out}: {256 + len(added_token_names())} tokens")
