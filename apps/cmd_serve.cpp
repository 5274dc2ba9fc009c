// taihri serve: the model kept loaded behind an HTTP/JSON endpoint (docs/serving.md).
#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/serve/server.h"
#include "apps/serve/session_pool.h"
#include "kernels/thread_pool.h"
#include "taihri/error.h"

namespace {

using taihri::Error;

const taihri::app::CommandSpec kServeSpec{
    "--model M [--host 127.0.0.1] [--port 8080] [--parallel N] [--queue Q] [--threads T]\n"
    "    [--timeout-ms MS] [--max-body-mb MB] [--api-key KEY] [--kv-cache f32|f16] [--verbose]",
    {
        {"model", "FILE", "the .taihri model file", false, 'm'},
        {"host", "ADDR", "address to bind (default 127.0.0.1); any non-loopback address needs --api-key"},
        {"port", "N", "TCP port (default 8080; 0: any free port). Ready when standard error says\n"
                      "'listening on http://HOST:PORT'"},
        {"parallel", "N", "sessions running requests at once, sharing the mapped model (default 1)"},
        {"queue", "N", "requests that may wait for a session; beyond it: 503 with Retry-After (default 8)"},
        {"threads", "N", "kernel threads per session (default 0: the physical cores shared out among them)", false, 't'},
        {"timeout-ms", "MS",
         "a request must arrive and start running within MS milliseconds of its connection being\n"
         "accepted: a slower upload is cut, a longer wait answered 504 (default 30000)"},
        {"max-body-mb", "MB", "largest request body, in MiB; larger: 413 (default 20)"},
        {"api-key", "KEY", "every endpoint but /health then needs 'Authorization: Bearer KEY'"},
        {"kv-cache", "f32|f16", "the text decoder's key/value cache type (default f32; f16 halves its memory)"},
        {"verbose", "", "print the model, kernel and grammar summary on standard error when it loads"},
    },
    {},
    0,
    "endpoints:\n"
    "  POST /v1/keypoints  multipart/form-data (parts 'image' and 'request') or application/json (with\n"
    "                      image_base64) -> the JSON `taihri run --json` writes, plus id\n"
    "  GET  /health        status, queue depth, uptime (never needs the key)\n"
    "  GET  /v1/model      the model summary of `taihri inspect`, as JSON\n"
    "  GET  /metrics       Prometheus text: requests by status, latency per stage, queue, tokens\n"
    "  GET  /              a debug page: choose an image, give intrinsics and a prompt, see the answer\n"
    "SIGTERM or SIGINT: stop accepting, answer every accepted request, exit 0. docs/serving.md has the API.\n"};

}  // namespace

TAIHRI_COMMAND(serve, kUser, "HTTP/JSON service: the model stays loaded and answers keypoint requests", kServeSpec) {
  taihri::app::ServerOptions options;
  options.model_path = flags.require("model");
  options.host = flags.get_or("host", options.host);
  options.api_key = flags.get_or("api-key", "");
  if (flags.has("api-key") && options.api_key.empty()) throw Error("--api-key must not be empty");
  if (options.api_key.empty() && !taihri::app::is_loopback_host(options.host)) {
    throw Error("--host " + options.host + " is reachable from other machines: give --api-key, or bind 127.0.0.1");
  }
  long long port = flags.get_int("port", 8080);
  if (port < 0 || port > 65535) throw Error("--port must be between 0 and 65535");
  options.port = int(port);
  long long parallel = flags.get_int("parallel", 1);
  long long queue = flags.get_int("queue", 8);
  if (parallel < 1 || parallel > 256) throw Error("--parallel must be between 1 and 256");
  if (queue < 0 || queue > 4096) throw Error("--queue must be between 0 and 4096");
  long long timeout_ms = flags.get_int("timeout-ms", 30000);
  if (timeout_ms < 1 || timeout_ms > 3'600'000) throw Error("--timeout-ms must be between 1 and 3600000");
  options.timeout = std::chrono::milliseconds(timeout_ms);
  long long body_mb = flags.get_int("max-body-mb", 20);
  if (body_mb < 1 || body_mb > 1024) throw Error("--max-body-mb must be between 1 and 1024");
  options.max_body_bytes = size_t(body_mb) << 20;

  taihri::SessionOptions session_options;
  long long threads = flags.get_int("threads", 0);
  if (threads < 0 || threads > 1024) throw Error("--threads must be between 0 and 1024");
  session_options.threads =
      threads ? int(threads) : std::max(1, taihri::kernels::physical_core_count() / int(parallel));
  session_options.verbose = flags.has("verbose");
  if (auto kv = flags.get("kv-cache")) {
    if (*kv == "f32") session_options.kv_cache = taihri::KvCache::kF32;
    else if (*kv == "f16") session_options.kv_cache = taihri::KvCache::kF16;
    else throw Error("--kv-cache must be f32 or f16");
  }

  // Blocked before any thread exists, so every thread inherits the mask and the signals reach
  // only the sigwait below, never a kernel or HTTP thread in the middle of its work.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  taihri::app::SessionPool pool(options.model_path, session_options, int(parallel), int(queue));
  taihri::app::KeypointServer server(options, pool);
  int bound_port = server.bind();

  std::atomic<bool> finished{false};
  std::thread stopper([&] {
    int signal = 0;
    sigwait(&stop_signals, &signal);
    if (finished) return;
    std::fprintf(stderr, "taihri serve: %s, answering the accepted requests and stopping\n",
                 signal == SIGINT ? "SIGINT" : "SIGTERM");
    // stop() only acts on a running server; the signal may come before serve() has started.
    while (!server.is_serving() && !finished) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!finished) server.stop();
  });
  std::fprintf(stderr, "listening on http://%s:%d\n", options.host.c_str(), bound_port);
  std::fflush(stderr);
  server.serve();
  finished = true;
  pthread_kill(stopper.native_handle(), SIGTERM);  // wakes the sigwait when serve() ended by itself
  stopper.join();
  std::fprintf(stderr, "taihri serve: stopped\n");
  return 0;
}
