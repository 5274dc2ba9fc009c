// The server's memory over a long run: its resident set after 5,000 requests stays within 5% of
// what it was after the first 100 (no per-request growth). Minutes long, so it runs as its own CI
// step (`ctest -R ServeSoak`, .ci/run), outside the default suite.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "tests/serve/server_process.h"

namespace taihri::serve_test {
namespace {

long long rss_kb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stoll(line.substr(6));
  }
  return -1;
}

TEST(ServeSoak, ResidentSetStaysFlatOver5000Requests) {
  ServerProcess server({"--threads", "1", "--parallel", "2"});
  auto client = server.client();
  const std::string image = read_file(demo_frame(0));
  const std::string request = good_request().dump();
  long long after_100 = 0;
  for (int i = 1; i <= 5000; ++i) {
    auto res = post_multipart(client, image, request);
    ASSERT_TRUE(res) << "request " << i;
    ASSERT_EQ(res->status, 200) << res->body;
    if (i == 100) after_100 = rss_kb(server.pid());
  }
  const long long after_5000 = rss_kb(server.pid());
  ASSERT_GT(after_100, 0);
  std::printf("serve soak: RSS %lld kB after 100 requests, %lld kB after 5000 (%+.2f%%)\n", after_100, after_5000,
              100.0 * double(after_5000 - after_100) / double(after_100));
  EXPECT_LE(after_5000, after_100 * 105 / 100);
}

}  // namespace
}  // namespace taihri::serve_test
