// `taihri serve` under load and faults: concurrent clients get identical answers, overflow is
// answered 503 and a passed deadline 504 (without a model run), SIGTERM lets accepted requests
// finish, and clients that vanish or trickle bytes do not hurt the others.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <map>
#include <regex>

#include "tests/serve/server_process.h"

namespace taihri::serve_test {
namespace {

using Clock = std::chrono::steady_clock;

// Runs `clients` threads, each sending `per_client` requests with send(client_index, request_index).
template <typename Send>
void run_clients(int clients, int per_client, Send send) {
  std::vector<std::thread> threads;
  std::atomic<int> ready{0};
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      ++ready;
      while (ready < clients) std::this_thread::yield();  // start together, so that they overlap
      for (int r = 0; r < per_client; ++r) send(c, r);
    });
  }
  for (auto& t : threads) t.join();
}

// What `clients` x `per_client` multipart requests of the first demo frame got: answers by status
// (each also handed to `check`) and requests that got no HTTP answer at all.
struct Outcomes {
  std::map<int, int> by_status;
  int transport_errors = 0;
};

template <typename Check>
Outcomes post_frames(const ServerProcess& server, int clients, int per_client, Check check) {
  const std::string image = read_file(demo_frame(0));
  std::mutex mutex;
  Outcomes out;
  run_clients(clients, per_client, [&](int, int) {
    auto client = server.client();
    auto res = post_multipart(client, image, good_request().dump());
    std::lock_guard lock(mutex);
    if (!res) {
      ++out.transport_errors;
      return;
    }
    ++out.by_status[res->status];
    check(*res);
  });
  return out;
}

long long metric(const std::string& text, const std::string& name) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex("\n" + name + " ([0-9]+)\n"))) return -1;
  return std::stoll(m[1].str());
}

TEST(ServeLoad, FourClientsGetIdenticalAnswers) {
  // Under the emulator a request takes about a second, so the 1,000 requests would take longer
  // than the emulated runs' timeout; 40 still interleave four clients on two slots.
  constexpr int kClients = 4, kPerClient = TAIHRI_EMULATED ? 10 : 250;
  ServerProcess server({"--threads", "1", "--parallel", "2"});
  std::vector<std::string> images;
  std::vector<Json> requests, expected;
  for (int f = 0; f < 4; ++f) {
    images.push_back(read_file(demo_frame(f)));
    Json request = good_request();
    request["intrinsics"] = demo_intrinsics(f);
    requests.push_back(request);
    expected.push_back(comparable(run_cli_json(demo_frame(f), request)));
  }
  std::mutex mutex;
  std::vector<double> latencies_ms;
  std::map<std::string, int> failures;
  const auto start = Clock::now();
  run_clients(kClients, kPerClient, [&](int c, int r) {
    auto client = server.client();
    const int frame = (c + r) % 4;
    const auto sent = Clock::now();
    auto res = post_multipart(client, images[size_t(frame)], requests[size_t(frame)].dump());
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - sent).count();
    std::lock_guard lock(mutex);
    latencies_ms.push_back(ms);
    if (!res) {
      ++failures["transport: " + httplib::to_string(res.error())];
    } else if (res->status != 200) {
      ++failures["status " + std::to_string(res->status) + ": " + res->body];
    } else if (comparable(Json::parse(res->body)) != expected[size_t(frame)]) {
      ++failures["answer differs from taihri run for frame " + std::to_string(frame)];
    }
  });
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (const auto& [what, count] : failures) ADD_FAILURE() << count << " x " << what;
  std::sort(latencies_ms.begin(), latencies_ms.end());
  const size_t n = latencies_ms.size();
  ASSERT_EQ(n, size_t(kClients * kPerClient));
  std::printf("serve load: %d clients x %d requests, --parallel 2 --threads 1: %.1f requests/s, "
              "latency p50 %.1f ms, p99 %.1f ms\n",
              kClients, kPerClient, double(n) / seconds, latencies_ms[n / 2], latencies_ms[(n * 99) / 100]);
}

TEST(ServeLoad, OverflowIsAnswered503AndNothingIsDropped) {
  ServerProcess server({"--threads", "1", "--parallel", "1", "--queue", "2"});
  int retry_after_missing = 0;
  auto [by_status, transport_errors] = post_frames(server, 8, 6, [&](const httplib::Response& res) {
    if (res.status == 503) {
      if (res.get_header_value("Retry-After").empty()) ++retry_after_missing;
      EXPECT_EQ(Json::parse(res.body)["error"]["code"], "queue_full");
    }
  });
  EXPECT_EQ(transport_errors, 0);
  EXPECT_EQ(by_status[200] + by_status[503], 48);
  EXPECT_GT(by_status[503], 0);
  EXPECT_GT(by_status[200], 0);
  EXPECT_EQ(retry_after_missing, 0);
  auto metrics = server.client().Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metric(metrics->body, "taihri_model_runs_total"), by_status[200]);
}

TEST(ServeLoad, PassedDeadlineIs504WithoutAModelRun) {
  // A 60 ms deadline measures the machine's timing; under an emulator every step takes many times
  // longer, so uploads are cut before the test can tell a deadline from a slow machine.
  if (TAIHRI_EMULATED) GTEST_SKIP() << "a timing test of real hardware: skipped under the emulator";
  // 8 clients keep 8 requests of ~15 ms each in flight behind one session, so a request waits
  // about 100 ms, past the 60 ms deadline, unless it is lucky.
  constexpr int kClients = 8, kPerClient = 4;
  ServerProcess server({"--threads", "1", "--parallel", "1", "--queue", "16", "--timeout-ms", "60"});
  auto [by_status, transport_errors] = post_frames(server, kClients, kPerClient, [](const httplib::Response& res) {
    if (res.status == 504) {
      EXPECT_EQ(Json::parse(res.body)["error"]["code"], "deadline_exceeded");
    }
  });
  EXPECT_EQ(by_status[200] + by_status[504] + transport_errors, kClients * kPerClient);
  EXPECT_GT(by_status[504], 0);
  auto metrics = server.client().Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metric(metrics->body, "taihri_model_runs_total"), by_status[200]);
  // On a loaded machine an upload itself may outlast the deadline; the server then cuts it, and
  // counts it, rather than dropping it silently.
  EXPECT_EQ(metric(metrics->body, "taihri_connections_cut_total"), transport_errors);
}

TEST(ServeLoad, SigtermLetsAcceptedRequestsFinishAndExitsZero) {
  ServerProcess server({"--threads", "1", "--parallel", "1"});
  Json body = good_request();
  body["image_base64"] = base64(read_file(demo_frame(0)));
  const std::string text = body.dump();
  const Json expected = comparable(run_cli_json(demo_frame(0), good_request()));
  std::atomic<int> answered{0};
  std::vector<std::thread> clients;
  for (int c = 0; c < 4; ++c) {
    clients.emplace_back([&] {
      auto client = server.client();
      // The upload stalls half-way, so the request is surely in flight when SIGTERM comes.
      auto res = client.Post(
          "/v1/keypoints", text.size(),
          [&](size_t offset, size_t, httplib::DataSink& sink) {
            if (offset == 0) {
              sink.write(text.data(), text.size() / 2);
              std::this_thread::sleep_for(std::chrono::milliseconds(600));
            } else {
              sink.write(text.data() + offset, text.size() - offset);
            }
            return true;
          },
          "application/json");
      ASSERT_TRUE(res) << httplib::to_string(res.error());
      EXPECT_EQ(res->status, 200) << res->body;
      EXPECT_EQ(comparable(Json::parse(res->body)), expected);
      ++answered;
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  const int status = server.terminate_and_wait();
  for (auto& t : clients) t.join();
  EXPECT_EQ(answered, 4);
  ASSERT_TRUE(WIFEXITED(status)) << status;
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_NE(server.stderr_text().find("taihri serve: stopped"), std::string::npos) << server.stderr_text();
  auto after = server.client(std::chrono::seconds(2)).Get("/health");
  EXPECT_FALSE(after);
}

TEST(ServeLoad, ClientsVanishingMidUploadAndMidAnswerDoNotHurt) {
  ServerProcess server({"--threads", "1"});
  Json body = good_request();
  body["image_base64"] = base64(read_file(demo_frame(0)));
  const std::string text = body.dump();
  for (int i = 0; i < 5; ++i) {
    int fd = connect_raw(server.port());
    ASSERT_GE(fd, 0);
    const std::string head = "POST /v1/keypoints HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: " +
                             std::to_string(text.size()) + "\r\n\r\n";
    ::send(fd, head.data(), head.size(), MSG_NOSIGNAL);
    ::send(fd, text.data(), text.size() / 3, MSG_NOSIGNAL);
    ::close(fd);
  }
  for (int i = 0; i < 5; ++i) {  // the whole request, then gone before the answer is written
    int fd = connect_raw(server.port());
    ASSERT_GE(fd, 0);
    const std::string request = "POST /v1/keypoints HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: " +
                                std::to_string(text.size()) + "\r\n\r\n" + text;
    ::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
    ::close(fd);
  }
  auto client = server.client();
  for (int i = 0; i < 3; ++i) {
    auto res = post_json(client, body);
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200) << res->body;
  }
  EXPECT_EQ(client.Get("/health")->status, 200);
}

TEST(ServeLoad, SlowlorisIsCutAtTheTimeoutWhileOthersAreServed) {
  ServerProcess server({"--threads", "1", "--timeout-ms", "1500"});
  std::atomic<double> cut_after_s{-1};
  std::thread slow([&] {
    int fd = connect_raw(server.port());
    ASSERT_GE(fd, 0);
    const std::string head = "POST /v1/keypoints HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                             "Content-Length: 10\r\nX-Padding: " + std::string(200, 'a') + "\r\n\r\n";
    const auto start = Clock::now();
    for (size_t i = 0; i < head.size(); ++i) {
      char probe;
      bool closed = ::send(fd, &head[i], 1, MSG_NOSIGNAL) < 0 || ::recv(fd, &probe, 1, MSG_DONTWAIT) == 0;
      if (closed) {
        cut_after_s = std::chrono::duration<double>(Clock::now() - start).count();
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ::close(fd);
  });
  auto client = server.client();
  const std::string image = read_file(demo_frame(1));
  for (int i = 0; i < 5; ++i) {
    auto res = post_multipart(client, image, good_request().dump());
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200) << res->body;
  }
  slow.join();
  EXPECT_GE(cut_after_s, 1.3);
  EXPECT_LE(cut_after_s, 5.0);
  auto metrics = client.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metric(metrics->body, "taihri_connections_cut_total"), 1);
}

}  // namespace
}  // namespace taihri::serve_test
