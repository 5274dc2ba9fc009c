// The debug page (GET /) in a real browser: headless Chromium loads it against a running server,
// the page fetches a demo frame, posts it with its intrinsics and a prompt, and draws the answer;
// the test reads the drawn keypoints from the DOM and checks them against `taihri run`'s answer.
// Skipped, with a message, where Chromium is not installed.
#include <gtest/gtest.h>
#include <httplib.h>

#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>
#include <thread>

#include "tests/serve/server_process.h"

namespace taihri::serve_test {
namespace {

std::string chromium() {
  for (const char* path : {"/usr/bin/chromium", "/usr/bin/chromium-browser"}) {
    if (std::filesystem::exists(path)) return path;
  }
  return "";
}

std::string output_of(const std::string& cmd) {
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (!pipe) return "";
  std::string out;
  char buffer[4096];
  while (size_t n = std::fread(buffer, 1, sizeof buffer, pipe)) out.append(buffer, n);
  ::pclose(pipe);
  return out;
}

TEST(ServeBrowser, DebugPageDrawsTheAnswerOfADemoFrame) {
  const std::string browser = chromium();
  if (browser.empty()) GTEST_SKIP() << "Chromium is not installed (apt-get install chromium): the browser test is skipped";
  ServerProcess server({"--threads", "1"});
  // The frame comes from a second origin, as a user's file would from disk.
  httplib::Server files;
  const std::string frame = read_file(demo_frame(0));
  files.Get("/frame.png", [&](const httplib::Request&, httplib::Response& res) {
    res.set_header("Access-Control-Allow-Origin", "*");
    res.set_content(frame, "image/png");
  });
  const int files_port = files.bind_to_any_port("127.0.0.1");
  std::thread files_thread([&] { files.listen_after_bind(); });

  const Json k = demo_intrinsics();
  const std::string url = "http://127.0.0.1:" + std::to_string(server.port()) + "/?frame=http://127.0.0.1:" +
                          std::to_string(files_port) + "/frame.png&fx=" + k["fx"].dump() + "&cx=" + k["cx"].dump() +
                          "&cy=" + k["cy"].dump() + "&prompt=Shake%20my%20right%20hand.";
  const auto profile = std::filesystem::temp_directory_path() / ("chromium-" + std::to_string(::getpid()));
  // A browser's first start on a busy machine can dump the page while the answer is still on its
  // way ("asking..."); that is the browser's timing, not the page's, so it gets three tries.
  std::string dom;
  for (int attempt = 0; attempt < 3 && dom.find("data-drawn=") == std::string::npos; ++attempt) {
    dom = output_of(browser + " --headless=new --no-sandbox --disable-gpu --no-first-run " + "--user-data-dir=" +
                    profile.string() + " --virtual-time-budget=30000 " + "--dump-dom '" + url + "' 2>/dev/null");
  }
  files.stop();
  files_thread.join();
  std::filesystem::remove_all(profile);

  std::smatch drawn;
  ASSERT_TRUE(std::regex_search(dom, drawn, std::regex(R"re(data-drawn="(\d+)")re"))) << dom.substr(0, 4000);
  EXPECT_GE(std::stoi(drawn[1].str()), 1);
  const Json expected = run_cli_json(demo_frame(0), good_request());
  for (const auto& [name, point] : expected["keypoints_2d"].items()) {
    std::smatch circle;
    const std::regex pattern("<circle cx=\"([-0-9.e]+)\" cy=\"([-0-9.e]+)\"[^>]*data-joint=\"" + name + "\"");
    ASSERT_TRUE(std::regex_search(dom, circle, pattern)) << name << " is not drawn";
    EXPECT_NEAR(std::stod(circle[1].str()), point[0].get<double>(), 1e-6) << name;
    EXPECT_NEAR(std::stod(circle[2].str()), point[1].get<double>(), 1e-6) << name;
  }
}

}  // namespace
}  // namespace taihri::serve_test
