// `taihri run --stream`: one request JSON per line on stdin (docs/serving.md, "Stream mode"), one
// answer line per request on stdout in the same order; the model is loaded once for all of them.
#pragma once

#include <cstdio>
#include <istream>

#include "taihri/session.h"

namespace taihri::app {

// Answers every non-blank line of `in`; a bad line gets {"id": ..., "error": {...}} and the next
// line is read as usual. Returns the number of lines answered with an error.
int run_stream(Session& session, std::istream& in, std::FILE* out);

}  // namespace taihri::app
