#!/usr/bin/env python3
"""Generate tokenizer/unicode_tables.cpp: the code-point classes and NFC data of the tokenizer.

Usage (from the repository root):
    python3 scripts/gen_unicode_tables.py \
        --classes ../shared/tokenizer/unicode_classes_rust.json \
        --ucd /usr/share/unicode \
        --out tokenizer/unicode_tables.cpp

Inputs:
- unicode_classes_rust.json: the exact code-point sets Hugging Face tokenizers' regex engine
  (Oniguruma) matches for \\s, \\p{L} and \\p{N}. They differ from any one Unicode version's
  properties, so they are taken as they are, never derived here.
- Debian's `unicode-data` package (UnicodeData.txt, CompositionExclusions.txt, DerivedAge.txt,
  DerivedCoreProperties.txt, PropList.txt) for NFC and for the word characters of added tokens'
  single_word check, which HF tests with the Rust regex crate's \\w: Alphabetic, marks,
  decimal digits, connector punctuation and Join_Control.

HF tokenizers normalizes with the unicode-normalization-alignments crate, which carries
Unicode 9.0 normalization data: marks and composites added later are unknown to it (combining
class 0, no decomposition). --max-age keeps only characters of that age or older in the NFC
tables so composition and reordering agree with it exactly.
"""

import argparse
import json
import os
import sys

MAX_CP = 0x110000
BLOCK = 256

FLAG_LETTER = 1
FLAG_NUMBER = 2
FLAG_SPACE = 4
FLAG_NFC_SAFE = 8
FLAG_WORD = 16

HANGUL_S_BASE, HANGUL_S_COUNT = 0xAC00, 11172


def parse_ranges_file(path):
    """Yields (lo, hi, fields) of a UCD `cp[..cp] ; a ; b  # comment` file."""
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            parts = [p.strip() for p in line.split(";")]
            if ".." in parts[0]:
                lo, hi = (int(x, 16) for x in parts[0].split(".."))
            else:
                lo = hi = int(parts[0], 16)
            yield lo, hi, parts[1:]


def version_tuple(text):
    return tuple(int(x) for x in text.split("."))


def load_unicode_data(ucd, max_age):
    age = {}
    for lo, hi, fields in parse_ranges_file(os.path.join(ucd, "DerivedAge.txt")):
        v = version_tuple(fields[0])
        for cp in range(lo, hi + 1):
            age[cp] = v

    def known(cp):
        return cp in age and age[cp] <= max_age

    ccc = {}
    decomp = {}
    with open(os.path.join(ucd, "UnicodeData.txt"), encoding="utf-8") as f:
        for line in f:
            fields = line.rstrip("\n").split(";")
            cp = int(fields[0], 16)
            if not known(cp):
                continue
            if int(fields[3]) != 0:
                ccc[cp] = int(fields[3])
            mapping = fields[5]
            if mapping and not mapping.startswith("<"):
                decomp[cp] = [int(x, 16) for x in mapping.split()]

    exclusions = set()
    for lo, hi, _ in parse_ranges_file(os.path.join(ucd, "CompositionExclusions.txt")):
        for cp in range(lo, hi + 1):
            exclusions.add(cp)

    word = set()
    for lo, hi, fields in parse_ranges_file(os.path.join(ucd, "DerivedCoreProperties.txt")):
        if fields[0] == "Alphabetic":
            word.update(range(lo, hi + 1))
    for lo, hi, fields in parse_ranges_file(os.path.join(ucd, "PropList.txt")):
        if fields[0] == "Join_Control":
            word.update(range(lo, hi + 1))
    for lo, hi, fields in parse_ranges_file(os.path.join(ucd, "extracted", "DerivedGeneralCategory.txt")):
        if fields[0] in ("Mn", "Mc", "Me", "Nd", "Pc"):
            word.update(range(lo, hi + 1))
    return ccc, decomp, exclusions, word


def full_decomposition(cp, decomp):
    if cp not in decomp:
        return [cp]
    out = []
    for c in decomp[cp]:
        out.extend(full_decomposition(c, decomp))
    return out


def build_nfc(ccc, decomp, exclusions):
    full = {cp: full_decomposition(cp, decomp) for cp in decomp}
    compose = {}
    for cp, pair in decomp.items():
        if len(pair) != 2 or cp in exclusions or ccc.get(cp, 0) != 0 or ccc.get(pair[0], 0) != 0:
            continue  # singletons, exclusions and non-starter decompositions never recompose
        compose[(pair[0], pair[1])] = cp
    seconds = {b for (_, b) in compose}
    # A code point is NFC-safe when a string made only of safe code points is already in NFC:
    # combining class 0, no decomposition that fails to recompose to itself, and never the
    # second half of a composition. Hangul syllables compose and decompose algorithmically and
    # are safe; the trailing jamo that combine with them are not.
    unsafe = set(ccc) | seconds
    for cp, pair in decomp.items():
        if compose.get(tuple(pair)) != cp:
            unsafe.add(cp)
    unsafe.update(range(0x1161, 0x1176))  # Hangul V jamo
    unsafe.update(range(0x11A8, 0x11C3))  # Hangul T jamo
    return full, compose, unsafe


def two_stage(values):
    """Splits a per-code-point byte table into a block index and unique 256-entry blocks."""
    blocks = {}
    index = []
    data = []
    for start in range(0, MAX_CP, BLOCK):
        block = tuple(values[start:start + BLOCK])
        if block not in blocks:
            blocks[block] = len(blocks)
            data.extend(block)
        index.append(blocks[block])
    return index, data


def c_array(ctype, name, values, per_line=16):
    lines = [f"extern const {ctype} {name}[{len(values)}] = {{"]
    for i in range(0, len(values), per_line):
        lines.append("    " + ", ".join(str(v) for v in values[i:i + per_line]) + ",")
    lines.append("};")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--classes", required=True, help="unicode_classes_rust.json")
    parser.add_argument("--ucd", default="/usr/share/unicode", help="folder of the UCD text files")
    parser.add_argument("--max-age", default="9.0",
                        help="newest Unicode version whose characters the NFC tables know")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    with open(args.classes, encoding="utf-8") as f:
        rust = json.load(f)["classes"]
    ccc, decomp, exclusions, word = load_unicode_data(args.ucd, version_tuple(args.max_age))
    full, compose, unsafe = build_nfc(ccc, decomp, exclusions)

    flags = [0] * MAX_CP
    for name, bit in (("\\p{L}", FLAG_LETTER), ("\\p{N}", FLAG_NUMBER), ("\\s", FLAG_SPACE)):
        total = 0
        for lo, hi in rust[name]["ranges"]:
            for cp in range(lo, hi + 1):
                flags[cp] |= bit
            total += hi - lo + 1
        if total != rust[name]["count"]:
            sys.exit(f"{name}: ranges cover {total} code points, the file says {rust[name]['count']}")
    for cp in range(MAX_CP):
        if cp not in unsafe:
            flags[cp] |= FLAG_NFC_SAFE
        if cp in word:
            flags[cp] |= FLAG_WORD

    flag_index, flag_blocks = two_stage(flags)
    ccc_index, ccc_blocks = two_stage([ccc.get(cp, 0) for cp in range(MAX_CP)])

    decomp_cps = sorted(full)
    decomp_pool = []
    decomp_spans = []  # offset << 8 | length
    for cp in decomp_cps:
        decomp_spans.append(len(decomp_pool) << 8 | len(full[cp]))
        decomp_pool.extend(full[cp])
    comp_keys = sorted(compose)
    comp_packed = [a << 21 | b for (a, b) in comp_keys]
    comp_values = [compose[k] for k in comp_keys]

    out = [
        "// GENERATED by scripts/gen_unicode_tables.py; do not edit. Regenerate with:",
        "//   python3 scripts/gen_unicode_tables.py --classes ../shared/tokenizer/unicode_classes_rust.json",
        f"//       --ucd /usr/share/unicode --max-age {args.max_age} --out tokenizer/unicode_tables.cpp",
        "// (the UCD files come from Debian's unicode-data package).",
        "#include \"tokenizer/unicode_tables.h\"",
        "",
        "namespace taihri::tok::tables {",
        "",
        c_array("uint16_t", "kFlagIndex", flag_index),
        c_array("uint8_t", "kFlagBlocks", flag_blocks, 32),
        c_array("uint16_t", "kCccIndex", ccc_index),
        c_array("uint8_t", "kCccBlocks", ccc_blocks, 32),
        f"extern const size_t kDecompCount = {len(decomp_cps)};",
        c_array("char32_t", "kDecompCodePoints", decomp_cps, 12),
        c_array("uint32_t", "kDecompSpans", decomp_spans, 12),
        c_array("char32_t", "kDecompPool", decomp_pool, 12),
        f"extern const size_t kCompCount = {len(comp_keys)};",
        c_array("uint64_t", "kCompPairs", comp_packed, 8),
        c_array("char32_t", "kCompResults", comp_values, 12),
        "",
        "}  // namespace taihri::tok::tables",
        "",
    ]
    with open(args.out, "w", encoding="utf-8") as f:
        f.write("\n".join(out))
    print(f"{args.out}: {len(flag_blocks) // BLOCK} flag blocks, {len(ccc_blocks) // BLOCK} ccc blocks, "
          f"{len(decomp_cps)} decompositions, {len(comp_keys)} compositions")


if __name__ == "__main__":
    main()
