// consumer_session MODEL FRAME.ppm FX FY CX CY PROMPT: the result JSON of one request through
// the C++ Session API, from the installed headers alone.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "ppm.h"
#include "taihri/error.h"
#include "taihri/result_json.h"
#include "taihri/session.h"
#include "taihri/version.h"

int main(int argc, char** argv) {
  if (argc != 8) {
    std::fprintf(stderr, "usage: consumer_session MODEL FRAME.ppm FX FY CX CY PROMPT\n");
    return 2;
  }
  taihri::Request request;
  std::unique_ptr<uint8_t, decltype(&std::free)> pixels(
      read_ppm(argv[2], &request.image.width, &request.image.height), &std::free);
  if (!pixels) return 1;
  request.image.data = pixels.get();
  request.intrinsics = {std::atof(argv[3]), std::atof(argv[4]), std::atof(argv[5]), std::atof(argv[6])};
  request.instruction = argv[7];
  try {
    taihri::SessionOptions options;
    options.threads = 1;
    auto session = taihri::Session::open(argv[1], options);
    taihri::ResultJsonOptions json;
    json.indent = -1;
    std::printf("%s\n%s\n", TAIHRI_VERSION_STRING, taihri::result_to_json(session->run(request), json).c_str());
  } catch (const taihri::Error& e) {
    std::fprintf(stderr, "consumer_session: %s\n", e.what());
    return 1;
  }
  return 0;
}
