#!/usr/bin/env bash
# Predicts the cycles of the ARM q8_0/q4_0 kernels' inner loops with llvm-mca, for cores we have
# no board of: compiles kernels/matmul__{neon,dotprod,i8mm}.cpp to assembly with the marks of
# kernels/mca_markers.h (one region = one iteration of a register tile's loop), runs llvm-mca on
# each region for each core model, and prints a markdown table: predicted cycles per iteration,
# the multiply-accumulates (MACs) it does, the cycles its multiply instructions alone need at the
# model's own throughput for them ("peak"), and the share peak / predicted.
#
# Usage: bench/arm_mca.sh            (from anywhere; writes nothing in the repository)
# Needs the cross compiler (scripts/test-arm.sh installs it), llvm-mca-19 and python3.
# Environment: TAIHRI_MCA_CXX (default aarch64-linux-gnu-g++, the compiler the ARM builds use),
# TAIHRI_MCA_OPT (default -O3, CMake's Release level), LLVM_MCA (default llvm-mca-19),
# TAIHRI_MCA_MODELS (default "neoverse-n1 cortex-a78ae neoverse-v2").
# A compiler that leaves an inner loop rolled or schedules part of an iteration outside its marks
# (clang-14 -O2 does both) makes a region that is not one iteration: the script refuses it.
set -euo pipefail
cd "$(dirname "$0")/.."
CXX="${TAIHRI_MCA_CXX:-aarch64-linux-gnu-g++}"
OPT="${TAIHRI_MCA_OPT:--O3}"
MCA="${LLVM_MCA:-llvm-mca-19}"
MODELS=(${TAIHRI_MCA_MODELS:-neoverse-n1 cortex-a78ae neoverse-v2})
for tool in "${CXX%% *}" "$MCA" python3; do
  if ! command -v "$tool" >/dev/null; then
    echo "arm_mca: $tool not found (the cross compiler: g++-aarch64-linux-gnu, as scripts/test-arm.sh installs it; llvm-mca-19: apt-get install llvm-19)" >&2
    exit 1
  fi
done
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# The -march of each ISA file, as taihri_isa_sources gives it (cmake/taihri.cmake) over the
# armv8-a baseline of cmake/toolchain-aarch64.cmake.
declare -A march=([neon]=armv8-a [dotprod]=armv8.2-a+dotprod [i8mm]=armv8.6-a+dotprod+i8mm)

for isa in neon dotprod i8mm; do
  # shellcheck disable=SC2086 # TAIHRI_MCA_CXX may carry flags (clang-14 --target=...)
  $CXX -march="${march[$isa]}" $OPT -std=c++20 -I. -Iinclude -DTAIHRI_MCA_MARKERS -S \
    "kernels/matmul__$isa.cpp" -o "$work/$isa.s"
  # clang prints an inline asm '#' comment as '//', which llvm-mca does not read as a mark.
  sed -i 's|// LLVM-MCA-|# LLVM-MCA-|' "$work/$isa.s"
  # One file per region, named after it.
  awk -v dir="$work" '/# LLVM-MCA-BEGIN/ {out = dir "/" $3 ".region"; next}
                      /# LLVM-MCA-END/ {out = ""; next}
                      out != "" {print > out}' "$work/$isa.s"
done

for region in "$work"/*.region; do
  name="$(basename "$region" .region)"
  for model in "${MODELS[@]}"; do
    # A core without the region's instructions (smmla on an Armv8.2 core) does not assemble it.
    if ! "$MCA" -mtriple=aarch64 -mcpu="$model" -iterations=100 -instruction-info -resource-pressure \
      -bottleneck-analysis "$region" > "$work/$name.$model.mca" 2> "$work/$name.$model.err"; then
      grep -q "instruction requires" "$work/$name.$model.err" || { cat "$work/$name.$model.err" >&2; exit 1; }
      continue
    fi
    echo "$name $model $region $work/$name.$model.mca"
  done
done | python3 -c '
import os, re, sys

MULTIPLIES = {"sdot": 16, "smmla": 32, "smull": 8, "smull2": 8}  # int8 MACs per instruction

def parse(region, report):
    body = [l.split() for l in open(region) if l.startswith("\t") and not l.lstrip().startswith((".", "//", "#"))]
    if any(re.match(r"\.?L\w*:", l) for l in open(region)) or any(f[0] in ("b", "cbz", "cbnz", "tbz", "tbnz") or f[0].startswith("b.") for f in body):
        sys.exit(f"arm_mca: {os.path.basename(region)}: a label or branch inside the region: not one straight-line iteration")
    text = open(report).read()
    total = int(re.search(r"Total Cycles:\s+(\d+)", text).group(1))
    iterations = int(re.search(r"Iterations:\s+(\d+)", text).group(1))
    block = float(re.search(r"Block RThroughput:\s+([\d.]+)", text).group(1))
    info = text.split("Instructions:\n", 1)[1].split("\n\n", 1)[0]
    peak, count, macs_issued = 0.0, 0, 0
    for row in info.splitlines():
        fields = row.split()
        mnemonic = next(f for f in fields[3:] if re.match(r"[a-z]", f))
        if mnemonic in MULTIPLIES:
            peak += float(fields[2])
            count += 1
            macs_issued += MULTIPLIES[mnemonic]
    units = dict(re.findall(r"^\[([\d.]+)\]\s+- (\w+)", text.split("Resources:", 1)[1].split("\n\n", 1)[0], re.M))
    heads = text.split("Resource pressure per iteration:\n", 1)[1].splitlines()
    pressure = {units[h.strip("[]")]: float(v) for h, v in zip(heads[0].split(), heads[1].split()) if v != "-"}
    busiest = max(pressure.values())
    busy_units = sorted({re.sub(r"\d+$", "", u) for u, v in pressure.items() if v >= 0.98 * busiest})
    bottleneck = re.search(r"Throughput Bottlenecks:(.*?)\n\n", text, re.S)
    summary = "none found"
    if bottleneck:
        resource = re.search(r"Resource Pressure\s+\[ ([\d.]+)% \]", bottleneck.group(1))
        registers = re.search(r"Register Dependencies \[ ([\d.]+)% \]", bottleneck.group(1))
        summary = f"resources {resource.group(1) if resource else 0}%, register deps {registers.group(1) if registers else 0}%"
    model = re.sub(r"Unit.*", "", next(iter(units.values())))
    return total / iterations, block, peak, count, macs_issued, model, "/".join(busy_units), busiest, summary

print("| region (tile, k per iteration) | -mcpu (scheduling model) | MACs / iter | multiply instrs | peak cycles | Block RThroughput | cycles / iter (100 iter) | share of peak | MACs / cycle | busiest units (cycles / iter) | bottleneck analysis |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for line in sys.stdin:
    name, mcpu, region, report = line.split()
    rows, cols, k = map(int, re.search(r"_(\d+)x(\d+)_k(\d+)$", name).groups())
    macs = rows * cols * k
    cycles, block, peak, count, macs_issued, model, units, busiest, summary = parse(region, report)
    if macs_issued != macs:
        sys.exit(f"arm_mca: {name}: its multiplies cover {macs_issued} MACs, the tile needs {macs}: part of the iteration lies outside the marks")
    print(f"| {name} | {mcpu} ({model}) | {macs} | {count} | {peak:.1f} | {block:.1f} | {cycles:.1f} | {peak / cycles:.0%} | {macs / cycles:.1f} | {units} ({busiest:.1f}) | {summary} |")
'
