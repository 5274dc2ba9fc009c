#include "apps/serve/server.h"

#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <map>

#include <httplib.h>

#include "apps/request_json.h"
#include "apps/serve/deadline_stream.h"
#include "apps/serve/debug_page.h"
#include "apps/serve/metrics.h"
#include "runtime/model/model_file.h"
#include "taihri/error.h"

namespace taihri::app {

namespace {

using Clock = std::chrono::steady_clock;

// How long one write may wait for a client that does not read its answer.
constexpr std::chrono::milliseconds kWriteTimeout{5000};
// HTTP threads beyond the sessions and the queue: enough to answer 503s, /health and /metrics
// while every session and queue place is taken.
constexpr int kSpareHttpThreads = 8;

const std::map<std::string, std::string>& endpoint_methods() {
  static const std::map<std::string, std::string> methods = {
      {"/", "GET"}, {"/v1/keypoints", "POST"}, {"/health", "GET"}, {"/v1/model", "GET"}, {"/metrics", "GET"}};
  return methods;
}

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void send_error(httplib::Response& res, int status, const std::string& code, const std::string& message) {
  res.status = status;
  res.set_content(error_json(code, message).dump(-1, ' ', false, Json::error_handler_t::replace), "application/json");
}

int status_of(const RequestError& e) {
  if (e.code() == "image_too_large") return 413;
  if (e.code() == "unsupported_media_type") return 415;
  return 400;
}

// Compares the whole of both strings whatever they hold, so that the answer time does not tell a
// client how much of a guessed key was right.
bool same_secret(std::string_view given, std::string_view secret) {
  unsigned difference = given.size() == secret.size() ? 0 : 1;
  for (size_t i = 0; i < given.size(); ++i) {
    difference |= static_cast<unsigned char>(given[i]) ^ static_cast<unsigned char>(secret[i % secret.size()]);
  }
  return difference == 0;
}

bool is_json_content_type(const std::string& type) {
  std::string media = type.substr(0, type.find(';'));
  media.erase(std::remove_if(media.begin(), media.end(), [](unsigned char c) { return std::isspace(c); }), media.end());
  std::transform(media.begin(), media.end(), media.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return media == "application/json";
}

Json model_summary(const std::string& path, const Session& session) {
  ModelFile file = ModelFile::open(path);
  Json config = Json::object();
  // describe_config writes display text (strings quoted, numbers bare): keep the JSON types.
  for (const auto& [key, value] : describe_config(file.config())) {
    config[key] = Json::accept(value) ? Json::parse(value) : Json(value);
  }
  uint64_t tensor_bytes = 0;
  for (const auto& t : file.tensors()) tensor_bytes += t.size;
  return {{"path", path},
          {"format_version", file.version()},
          {"file_bytes", file.file_size()},
          {"tokenizer_bytes", file.tokenizer_section().size()},
          {"config", std::move(config)},
          {"tensors", file.tensors().size()},
          {"tensor_bytes", tensor_bytes},
          {"summary", session.describe()}};
}

// The connection that the calling thread is serving (httplib runs a request's handlers on the
// thread that reads it), so that handlers can see its deadline.
thread_local const DeadlineStream* current_connection = nullptr;

// httplib's server with its connection loop replaced: one request per connection, read through a
// DeadlineStream, and answered even when stop() came after the connection was accepted.
class DeadlineHttpServer : public httplib::Server {
 public:
  DeadlineHttpServer(std::chrono::milliseconds timeout, ServerMetrics& metrics) : timeout_(timeout), metrics_(metrics) {}

 private:
  bool process_and_close_socket(::socket_t socket) override {
    DeadlineStream stream(socket, Clock::now() + timeout_, kWriteTimeout);
    current_connection = &stream;
    bool connection_closed = false;
    bool answered = process_request(stream, /*close_connection=*/true, connection_closed, nullptr);
    current_connection = nullptr;
    if (stream.deadline_passed()) metrics_.count_connection_cut();
    ::shutdown(socket, SHUT_RDWR);
    ::close(socket);
    return answered;
  }

  std::chrono::milliseconds timeout_;
  ServerMetrics& metrics_;
};

}  // namespace

class KeypointServer::Impl {
 public:
  Impl(const ServerOptions& options, SessionPool& pool)
      : options_(options),
        pool_(pool),
        http_(options.timeout, metrics_),
        model_(model_summary(options.model_path, pool.first_session()).dump()) {
    int threads = pool.parallel() + pool.queue_capacity() + kSpareHttpThreads;
    http_.new_task_queue = [threads] { return new httplib::ThreadPool(size_t(threads)); };
    http_.set_payload_max_length(options.max_body_bytes);
    http_.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      return authorize(req, res) ? httplib::Server::HandlerResponse::Unhandled
                                 : httplib::Server::HandlerResponse::Handled;
    });
    http_.set_error_handler(httplib::Server::HandlerWithResponse(
        [this](const httplib::Request& req, httplib::Response& res) { return describe_http_error(req, res); }));
    http_.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr thrown) {
      std::string what = "unknown exception";
      try {
        std::rethrow_exception(thrown);
      } catch (const std::exception& e) {
        what = e.what();
      } catch (...) {
      }
      send_error(res, 500, "internal_error", "the server failed on this request: " + what);
    });
    http_.set_logger([this](const httplib::Request&, const httplib::Response& res) { metrics_.count_response(res.status); });
    http_.Post("/v1/keypoints", [this](const httplib::Request& req, httplib::Response& res) { keypoints(req, res); });
    http_.Get("/", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(debug_page_html(), "text/html; charset=utf-8");
    });
    http_.Get("/health", [this](const httplib::Request&, httplib::Response& res) { health(res); });
    http_.Get("/v1/model", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(model_, "application/json");
    });
    http_.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(metrics_.prometheus_text(pool_.waiting(), pool_.running(), pool_.parallel(), seconds_since(ready_)),
                      "text/plain; version=0.0.4");
    });
  }

  int bind() {
    int port = options_.port == 0 ? http_.bind_to_any_port(options_.host)
                                  : (http_.bind_to_port(options_.host, options_.port) ? options_.port : -1);
    if (port < 0) throw Error("cannot listen on " + options_.host + ":" + std::to_string(options_.port) +
                              " (address in use, or not an address of this machine)");
    ready_ = Clock::now();
    return port;
  }

  void serve() { http_.listen_after_bind(); }
  void stop() { http_.stop(); }
  bool is_serving() const { return http_.is_running(); }

 private:
  bool authorize(const httplib::Request& req, httplib::Response& res) const {
    // /health stays open, as llama-server's: supervisors probe it without the key; the debug page
    // is static (its requests carry the key the user types).
    if (options_.api_key.empty() || req.path == "/health" || req.path == "/") return true;
    const std::string auth = req.get_header_value("Authorization");
    const std::string scheme = "Bearer ";
    if (auth.size() > scheme.size() && auth.compare(0, scheme.size(), scheme) == 0 &&
        same_secret(std::string_view(auth).substr(scheme.size()), options_.api_key)) {
      return true;
    }
    res.set_header("WWW-Authenticate", "Bearer");
    send_error(res, 401, "unauthorized",
               auth.empty() ? "this server needs an API key: send the header 'Authorization: Bearer KEY'"
                            : "the API key is wrong (expected 'Authorization: Bearer KEY')");
    return false;
  }

  // Errors that httplib answers itself (no route, a body over the limit, a request it cannot
  // parse) reach the client as JSON like every other error; a handler's own error is kept.
  httplib::Server::HandlerResponse describe_http_error(const httplib::Request& req, httplib::Response& res) const {
    if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
    if (res.status == 404) {
      auto known = endpoint_methods().find(req.path);
      if (known != endpoint_methods().end()) {
        res.set_header("Allow", known->second);
        send_error(res, 405, "method_not_allowed", req.path + " takes " + known->second + ", not " + req.method);
      } else {
        send_error(res, 404, "not_found", "no endpoint " + req.path + " (POST /v1/keypoints, GET /health, /v1/model, /metrics)");
      }
    } else if (res.status == 413) {
      send_error(res, 413, "body_too_large",
                 "the body is larger than --max-body-mb (" + std::to_string(options_.max_body_bytes >> 20) + " MiB)");
    } else if (res.status == 400) {
      send_error(res, 400, "bad_http",
                 "the HTTP request is malformed (request line, headers, chunked encoding or multipart body)");
    } else {
      send_error(res, res.status, "http_" + std::to_string(res.status),
                 "the request failed with HTTP status " + std::to_string(res.status));
    }
    return httplib::Server::HandlerResponse::Handled;
  }

  void health(httplib::Response& res) const {
    Json body = {{"status", "ok"},
                 {"model", options_.model_path},
                 {"parallel", pool_.parallel()},
                 {"queue_capacity", pool_.queue_capacity()},
                 {"queue_depth", pool_.waiting()},
                 {"running", pool_.running()},
                 {"uptime_s", seconds_since(ready_)}};
    res.set_content(body.dump(), "application/json");
  }

  // The request and the image bytes (in the request body) of a keypoint request.
  ParsedRequest read_keypoint_request(const httplib::Request& req, std::string_view& image) const {
    if (req.is_multipart_form_data()) {
      const httplib::MultipartFormData* image_part = nullptr;
      const httplib::MultipartFormData* request_part = nullptr;
      for (const auto& [name, part] : req.files) {
        const httplib::MultipartFormData** slot = name == "image" ? &image_part : name == "request" ? &request_part : nullptr;
        if (!slot) throw RequestError("invalid_request", "unexpected multipart part '" + name + "' (parts: image, request)");
        if (*slot) throw RequestError("invalid_request", "the multipart part '" + name + "' is given twice");
        *slot = &part;
      }
      if (!request_part) throw RequestError("invalid_request", "the multipart part 'request' (the request JSON) is missing");
      if (!image_part) throw RequestError("invalid_request", "the multipart part 'image' (PNG, JPEG or WebP bytes) is missing");
      ParsedRequest parsed = parse_request(parse_json_bounded(request_part->content), ImageSource::kBytesOnly);
      if (parsed.image_bytes) {
        throw RequestError("invalid_request", "give the image once: the multipart part 'image' or image_base64, not both");
      }
      image = image_part->content;
      return parsed;
    }
    if (!is_json_content_type(req.get_header_value("Content-Type"))) {
      throw RequestError("unsupported_media_type",
                         "send application/json (with image_base64) or multipart/form-data (parts image and request)");
    }
    ParsedRequest parsed = parse_request(parse_json_bounded(req.body), ImageSource::kBytesOnly);
    if (!parsed.image_bytes) {
      throw RequestError("invalid_request", "image_base64 is missing (or send multipart/form-data with a part 'image')");
    }
    image = *parsed.image_bytes;
    return parsed;
  }

  void keypoints(const httplib::Request& req, httplib::Response& res) {
    const Clock::time_point arrived = Clock::now();
    const Clock::time_point deadline = current_connection ? current_connection->read_deadline() : arrived + options_.timeout;
    try {
      std::string_view image_bytes;
      ParsedRequest parsed = read_keypoint_request(req, image_bytes);
      check_image_header(image_bytes, options_.image_limits);
      std::unique_ptr<SessionPool::Place> place = pool_.try_enter();
      if (!place) {
        res.set_header("Retry-After", "1");
        send_error(res, 503, "queue_full",
                   "all " + std::to_string(pool_.parallel()) + " session(s) are busy and the queue of " +
                       std::to_string(pool_.queue_capacity()) + " is full; retry later");
        return;
      }
      RgbImage image = decode_image(image_bytes, options_.image_limits);
      const Clock::time_point queued = Clock::now();
      Session* session = place->wait_for_session(deadline);
      metrics_.observe(ServerMetrics::kQueue, seconds_since(queued));
      if (!session) {
        send_error(res, 504, "deadline_exceeded",
                   "no session was free within --timeout-ms (" + std::to_string(options_.timeout.count()) +
                       " ms) of the request's arrival; the model was not run");
        return;
      }
      AnsweredRequest answered = answer_request(*session, parsed, image);
      place.reset();
      for (const Result& result : answered.results) metrics_.observe_run(result.timings);
      if (parsed.questions.empty()) {
        res.set_content(answer_json(answered.results[0], parsed, answered.json[0], -1), "application/json");
      } else {
        // One answer per question, in order, under the request's id.
        Json body = Json::object();
        if (!parsed.id.is_null()) body["id"] = parsed.id;
        body["answers"] = Json::array();
        for (size_t i = 0; i < answered.results.size(); ++i) {
          body["answers"].push_back(Json::parse(result_to_json(answered.results[i], answered.json[i])));
        }
        res.set_content(body.dump(-1), "application/json");
      }
      metrics_.observe(ServerMetrics::kRequest, seconds_since(arrived));
    } catch (const RequestError& e) {
      send_error(res, status_of(e), e.code(), e.what());
    } catch (const Error& e) {
      // The session refuses what only it can check (a prompt longer than the context, ...).
      send_error(res, 400, "invalid_request", e.what());
    }
  }

  ServerOptions options_;
  SessionPool& pool_;
  ServerMetrics metrics_;
  DeadlineHttpServer http_;
  std::string model_;
  Clock::time_point ready_ = Clock::now();
};

KeypointServer::KeypointServer(const ServerOptions& options, SessionPool& pool)
    : impl_(std::make_unique<Impl>(options, pool)) {}
KeypointServer::~KeypointServer() = default;
int KeypointServer::bind() { return impl_->bind(); }
void KeypointServer::serve() { impl_->serve(); }
void KeypointServer::stop() { impl_->stop(); }
bool KeypointServer::is_serving() const { return impl_->is_serving(); }

bool is_loopback_host(const std::string& host) {
  if (host == "localhost") return true;
  in_addr v4{};
  if (::inet_pton(AF_INET, host.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  return ::inet_pton(AF_INET6, host.c_str(), &v6) == 1 && IN6_IS_ADDR_LOOPBACK(&v6);
}

}  // namespace taihri::app
