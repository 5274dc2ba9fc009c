// The debug page (GET /) in a real browser: headless Chromium loads it against a running server,
// the page fetches a demo frame, posts it with its intrinsics and a prompt, and draws the answer;
// the page reads the drawn keypoints back from its DOM and reports them, and the test checks them
// against `taihri run`'s answer.
// Skipped, with a message, where Chromium is not installed.
#include <gtest/gtest.h>
#include <httplib.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <condition_variable>
#include <mutex>

#include <cstdio>
#include <filesystem>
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

TEST(ServeBrowser, DebugPageDrawsTheAnswerOfADemoFrame) {
  const std::string browser = chromium();
  if (browser.empty()) GTEST_SKIP() << "Chromium is not installed (apt-get install chromium): the browser test is skipped";
  ServerProcess server({"--threads", "1"});
  // A second origin serves the frame (as a user's file would come from disk) and takes the page's
  // report of what it drew.
  httplib::Server side;
  const std::string frame = read_file(demo_frame(0));
  std::mutex mutex;
  std::condition_variable reported;
  std::string report;
  side.Get("/frame.png", [&](const httplib::Request&, httplib::Response& res) {
    res.set_header("Access-Control-Allow-Origin", "*");
    res.set_content(frame, "image/png");
  });
  side.Post("/report", [&](const httplib::Request& req, httplib::Response& res) {
    res.set_header("Access-Control-Allow-Origin", "*");
    std::lock_guard lock(mutex);
    report = req.body;
    reported.notify_all();
  });
  const int side_port = side.bind_to_any_port("127.0.0.1");
  std::thread side_thread([&] { side.listen_after_bind(); });

  const Json k = demo_intrinsics();
  const std::string origin = "http://127.0.0.1:" + std::to_string(side_port);
  const std::string url = "http://127.0.0.1:" + std::to_string(server.port()) + "/?frame=" + origin +
                          "/frame.png&report=" + origin + "/report&fx=" + k["fx"].dump() + "&cx=" + k["cx"].dump() +
                          "&cy=" + k["cy"].dump() + "&prompt=Shake%20my%20right%20hand.";
  const auto profile = std::filesystem::temp_directory_path() / ("chromium-" + std::to_string(::getpid()));
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string data_dir = "--user-data-dir=" + profile.string();
    std::freopen("/dev/null", "w", stderr);
    execl(browser.c_str(), browser.c_str(), "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
          data_dir.c_str(), url.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  {
    std::unique_lock lock(mutex);
    reported.wait_for(lock, std::chrono::seconds(60), [&] { return !report.empty(); });
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  side.stop();
  side_thread.join();
  std::filesystem::remove_all(profile);

  ASSERT_FALSE(report.empty()) << "the page reported nothing within 60 s";
  const Json page = Json::parse(report);
  EXPECT_EQ(page["status"].get<std::string>().rfind("drew ", 0), 0u) << page;
  const Json expected = run_cli_json(demo_frame(0), good_request());
  ASSERT_EQ(page["circles"].size(), expected["keypoints_2d"].size()) << page;
  for (const Json& circle : page["circles"]) {
    const Json& point = expected["keypoints_2d"][circle["joint"].get<std::string>()];
    EXPECT_NEAR(circle["cx"].get<double>(), point[0].get<double>(), 1e-6) << circle;
    EXPECT_NEAR(circle["cy"].get<double>(), point[1].get<double>(), 1e-6) << circle;
  }
}

}  // namespace
}  // namespace taihri::serve_test
