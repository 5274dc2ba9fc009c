// Repairs the checksums of a mutated .taihri file or tokenizer blob. Nearly every mutation breaks
// a checksum, so without this the fuzzer would spend its time in the checksum checks (which the
// loader's unit tests already cover) and never reach the parsing behind them.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "runtime/model/model_file.h"
#include "tokenizer/tokenizer.h"

namespace taihri::fuzz {

// Byte offsets of the tokenizer blob's header fields (tokenizer/tokenizer_blob.cpp).
inline constexpr size_t kBlobHeaderSize = 32, kBlobSizeOffset = 16, kBlobChecksumOffset = 24;

// Sets the blob's size field to its length and its checksum to what from_blob computes.
inline void repair_tokenizer_blob(std::span<uint8_t> blob) {
  if (blob.size() < kBlobHeaderSize) return;
  le::put_u64(blob.data() + kBlobSizeOffset, blob.size());
  le::put_u64(blob.data() + kBlobChecksumOffset, tok::blob_checksum(blob));
}

// The embedded tokenizer blob, the config and index checksums, then the header's own, for
// whichever sections the header places inside the file.
inline void repair_model_file(std::vector<uint8_t>& file) {
  if (file.size() < kModelHeaderSize) return;
  uint8_t* base = file.data();
  const auto section = [&](size_t offset_field, size_t size_field) -> std::span<uint8_t> {
    const uint64_t offset = le::get_u64(base + offset_field), size = le::get_u64(base + size_field);
    if (offset > file.size() || size > file.size() - offset) return {};
    return {base + offset, size};
  };
  repair_tokenizer_blob(section(header::kTokenizerOffset, header::kTokenizerSize));
  le::put_u32(base + header::kConfigCrc, crc32(section(header::kConfigOffset, header::kConfigSize)));
  le::put_u32(base + header::kIndexCrc, crc32(section(header::kIndexOffset, header::kIndexSize)));
  le::put_u32(base + header::kHeaderCrc, crc32({base, header::kHeaderCrc}));
}

}  // namespace taihri::fuzz
