// What the serve tests share: a `taihri serve` child process started on a free port, the demo
// model and frames, `taihri run --json`'s answer for comparison, and request builders.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

namespace taihri::serve_test {

using Json = nlohmann::ordered_json;

inline const std::string kDemoModel = std::string(TAIHRI_DEMO_DIR) + "/taihri-demo-q8.taihri";
inline std::string demo_frame(int i) { return std::string(TAIHRI_DEMO_DIR) + "/images/frame" + std::to_string(i) + ".png"; }

// The camera of apps/demo/images/frame0.json, which all demo frames share.
inline Json demo_intrinsics() { return {{"fx", 976.783}, {"cx", 441.041}, {"cy", 321.067}}; }
// Demo frame i's own camera (frameI.json: fx, fy, cx, cy).
Json demo_intrinsics(int i);

std::string read_file(const std::string& path);
std::string base64(const std::string& bytes);

// `taihri serve --model <demo> --port 0 <extra>`; the constructor returns once the server printed
// its listening line (or fails the test); the destructor stops it with SIGTERM.
class ServerProcess {
 public:
  explicit ServerProcess(const std::vector<std::string>& extra_args = {});
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  httplib::Client client(std::chrono::seconds timeout = std::chrono::seconds(20)) const;
  // Sends SIGTERM and waits; the exit status as waitpid reports it (-1 when it did not end in time).
  int terminate_and_wait(std::chrono::seconds limit = std::chrono::seconds(20));
  std::string stderr_text();

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  int stderr_fd_ = -1;
  std::thread drain_;
  std::mutex stderr_mutex_;
  std::string stderr_;
};

// The body fields of a good request for the demo model.
Json good_request(const std::string& prompt = "Shake my right hand.");

httplib::Result post_multipart(httplib::Client& client, const std::string& image_bytes, const std::string& request_json);
httplib::Result post_json(httplib::Client& client, const Json& body);

// What `taihri run --json` writes for this image and request fields (prompt or keypoints or task).
Json run_cli_json(const std::string& image_path, const Json& request);

// The answer without what legitimately differs between two runs of one request: timings, the id,
// the image path.
Json comparable(Json answer);

// A raw TCP connection to the server, for clients that misbehave below HTTP.
int connect_raw(int port);

}  // namespace taihri::serve_test
