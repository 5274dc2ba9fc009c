// The HTTP side of `taihri serve` (docs/serving.md): cpp-httplib routes for POST /v1/keypoints,
// GET /health, /v1/model and /metrics, the API key check, JSON errors for every failure, and the
// deadline of each request from the moment its connection is accepted.
#pragma once

#include <chrono>
#include <cstddef>
#include <memory>
#include <string>

#include "apps/serve/image_bytes.h"
#include "apps/serve/session_pool.h"

namespace taihri::app {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0: any free port
  std::string model_path;
  // A request must be received and its model run started within this time of its connection
  // being accepted: a slower upload is cut, a longer wait in the queue is answered 504.
  std::chrono::milliseconds timeout{30000};
  size_t max_body_bytes = size_t(20) << 20;
  std::string api_key;  // empty: no key (loopback only; checked by the caller)
  ImageLimits image_limits;
};

class KeypointServer {
 public:
  KeypointServer(const ServerOptions& options, SessionPool& pool);
  ~KeypointServer();

  // Binds the listening socket and returns its port; throws taihri::Error when it cannot.
  int bind();
  // Serves until stop(); every connection accepted before stop() is answered before it returns.
  void serve();
  // Stops accepting; safe to call from another thread once serve() runs (see is_serving()).
  void stop();
  bool is_serving() const;

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Whether `host` names this machine's loopback interface only (127.0.0.0/8, ::1, localhost).
bool is_loopback_host(const std::string& host);

}  // namespace taihri::app
