#include "tests/serve/server_process.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

namespace taihri::serve_test {

namespace {

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out.append("'\\''");
    else out.push_back(c);
  }
  out.push_back('\'');
  return out;
}

}  // namespace

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

std::string base64(const std::string& bytes) {
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    uint32_t v = uint32_t(uint8_t(bytes[i])) << 16 | uint32_t(uint8_t(bytes[i + 1])) << 8 | uint8_t(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += alphabet[(v >> s) & 63];
  }
  if (i + 1 == bytes.size()) {
    uint32_t v = uint32_t(uint8_t(bytes[i])) << 16;
    out += std::string{alphabet[v >> 18], alphabet[(v >> 12) & 63], '=', '='};
  } else if (i + 2 == bytes.size()) {
    uint32_t v = uint32_t(uint8_t(bytes[i])) << 16 | uint32_t(uint8_t(bytes[i + 1])) << 8;
    out += std::string{alphabet[v >> 18], alphabet[(v >> 12) & 63], alphabet[(v >> 6) & 63], '='};
  }
  return out;
}

ServerProcess::ServerProcess(const std::vector<std::string>& extra_args) {
  // A server that closes a connection must not kill the test process through SIGPIPE.
  ::signal(SIGPIPE, SIG_IGN);
  std::vector<std::string> args = {TAIHRI_CLI, "serve", "--model", kDemoModel, "--port", "0"};
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC) != 0) ADD_FAILURE() << "pipe failed";
  pid_ = ::fork();
  if (pid_ == 0) {
    ::dup2(pipe_fds[1], 2);
    int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(pipe_fds[1]);
  stderr_fd_ = pipe_fds[0];
  // Read the ready line, then keep draining stderr so that the server never blocks on it.
  std::string seen;
  const std::regex ready("listening on http://([^ :]+):([0-9]+)");
  auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  std::smatch match;
  while (!std::regex_search(seen, match, ready) || seen.find('\n', size_t(match.position(0))) == std::string::npos) {
    pollfd fd{stderr_fd_, POLLIN, 0};
    int left = int(std::chrono::duration_cast<std::chrono::milliseconds>(give_up - std::chrono::steady_clock::now()).count());
    if (left <= 0 || ::poll(&fd, 1, left) <= 0) break;
    char buffer[512];
    ssize_t n = ::read(stderr_fd_, buffer, sizeof buffer);
    if (n <= 0) break;
    seen.append(buffer, size_t(n));
  }
  if (std::regex_search(seen, match, ready)) {
    port_ = std::stoi(match[2].str());
  } else {
    ADD_FAILURE() << "taihri serve did not print its listening line; stderr:\n" << seen;
  }
  stderr_ = seen;
  drain_ = std::thread([this] {
    char buffer[512];
    for (ssize_t n; (n = ::read(stderr_fd_, buffer, sizeof buffer)) > 0;) {
      std::lock_guard lock(stderr_mutex_);
      stderr_.append(buffer, size_t(n));
    }
  });
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) terminate_and_wait();
  if (drain_.joinable()) drain_.join();
  if (stderr_fd_ >= 0) ::close(stderr_fd_);
}

httplib::Client ServerProcess::client(std::chrono::seconds timeout) const {
  httplib::Client c("127.0.0.1", port_);
  c.set_read_timeout(timeout);
  c.set_write_timeout(timeout);
  c.set_connection_timeout(timeout);
  return c;
}

int ServerProcess::terminate_and_wait(std::chrono::seconds limit) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, SIGTERM);
  auto give_up = std::chrono::steady_clock::now() + limit;
  int status = 0;
  while (::waitpid(pid_, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > give_up) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &status, 0);
      pid_ = -1;
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  pid_ = -1;
  return status;
}

std::string ServerProcess::stderr_text() {
  std::lock_guard lock(stderr_mutex_);
  return stderr_;
}

Json demo_intrinsics(int i) {
  const Json meta = Json::parse(read_file(std::string(TAIHRI_DEMO_DIR) + "/images/frame" + std::to_string(i) + ".json"));
  return {{"fx", meta["fx"]}, {"fy", meta["fy"]}, {"cx", meta["cx"]}, {"cy", meta["cy"]}};
}

Json good_request(const std::string& prompt) { return {{"intrinsics", demo_intrinsics()}, {"prompt", prompt}}; }

httplib::Result post_multipart(httplib::Client& client, const std::string& image_bytes, const std::string& request_json) {
  httplib::MultipartFormDataItems items = {{"image", image_bytes, "frame.png", "image/png"},
                                           {"request", request_json, "", "application/json"}};
  return client.Post("/v1/keypoints", items);
}

httplib::Result post_json(httplib::Client& client, const Json& body) {
  return client.Post("/v1/keypoints", body.dump(), "application/json");
}

Json run_cli_json(const std::string& image_path, const Json& request) {
  const Json& k = request.at("intrinsics");
  std::string cmd = std::string(TAIHRI_CLI) + " run --threads 1 --model " + shell_quote(kDemoModel) + " --image " +
                    shell_quote(image_path) + " --fx " + k.at("fx").dump() + " --cx " + k.at("cx").dump() + " --cy " +
                    k.at("cy").dump();
  if (k.contains("fy")) cmd += " --fy " + k.at("fy").dump();
  if (request.contains("prompt")) cmd += " --prompt " + shell_quote(request["prompt"].get<std::string>());
  if (request.contains("task")) cmd += " --task " + request["task"].get<std::string>();
  if (request.contains("keypoints")) {
    std::string list;
    for (const auto& name : request["keypoints"]) {
      if (!list.empty()) list.push_back(',');
      list.append(name.get<std::string>());
    }
    cmd += " --keypoints " + list;
  }
  const std::string out = (std::filesystem::temp_directory_path() /
                           ("serve-run-" + std::to_string(::getpid()) + "-" + std::to_string(std::rand()) + ".json"))
                              .string();
  if (request.contains("extrinsics")) {
    std::ofstream(out + ".extrinsics") << request["extrinsics"].dump();
    cmd += " --extrinsics " + out + ".extrinsics";
  }
  cmd += " --json " + out;
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  Json answer = Json::parse(read_file(out));
  std::filesystem::remove(out);
  std::filesystem::remove(out + ".extrinsics");
  return answer;
}

Json comparable(Json answer) {
  answer.erase("timings_ms");
  answer.erase("id");
  answer.erase("image");
  return answer;
}

int connect_raw(int port) {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(uint16_t(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

}  // namespace taihri::serve_test
