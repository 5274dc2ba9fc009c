// `taihri run --stream`: one request JSON per line on stdin (docs/serving.md, "Stream mode"), one
// answer line per request (or per question of its "questions") on stdout in the same order; the
// model is loaded once for all of them.
#pragma once

#include <cstdio>
#include <istream>
#include <optional>

#include "taihri/session.h"
#include "taihri/smoothing.h"

namespace taihri::app {

struct StreamOptions {
  // --smooth: each request's joints are filtered with the earlier frames of its "stream" (and
  // question), timed by its "timestamp_ms" (required then); the unfiltered values go under "raw".
  std::optional<OneEuroParams> smoothing;
  int smooth_reset = 5;
  bool full_precision = false;  // --full-precision: every digit of the answers' numbers
};

// Answers every non-blank line of `in`; a bad line gets {"id": ..., "error": {...}} and the next
// line is read as usual. Returns the number of lines answered with an error.
int run_stream(Session& session, std::istream& in, std::FILE* out, const StreamOptions& options = {});

}  // namespace taihri::app
