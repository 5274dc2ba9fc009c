// `taihri serve`'s endpoints: good requests answered exactly as `taihri run --json`, every kind
// of bad request answered 4xx with a JSON error (the server healthy after each), the API key.
#include <gtest/gtest.h>

#include <functional>

#include "tests/serve/server_process.h"

namespace taihri::serve_test {
namespace {

void expect_healthy(httplib::Client& client) {
  auto health = client.Get("/health");
  ASSERT_TRUE(health) << httplib::to_string(health.error());
  EXPECT_EQ(health->status, 200);
  EXPECT_EQ(Json::parse(health->body)["status"], "ok");
}

TEST(ServeApi, MultipartAndBase64AnswersEqualTaihriRun) {
  ServerProcess server({"--threads", "1"});
  auto client = server.client();
  const std::vector<Json> requests = {
      good_request(),
      {{"intrinsics", {{"fx", 902.182}, {"cx", 375.36}, {"cy", 240.221}}}, {"keypoints", {"left_shoulder", "left_wrist"}}},
      {{"intrinsics", demo_intrinsics()},
       {"task", "hand_shake"},
       {"extrinsics", {{"camera_to_base", {{0, 0, 1, 0.1}, {-1, 0, 0, 0}, {0, -1, 0, 1.2}, {0, 0, 0, 1}}}}}}};
  for (size_t i = 0; i < requests.size(); ++i) {
    const std::string image_path = demo_frame(int(i));
    const std::string image = read_file(image_path);
    Json expected = comparable(run_cli_json(image_path, requests[i]));

    Json with_id = requests[i];
    with_id["id"] = "multipart-" + std::to_string(i);
    auto multipart = post_multipart(client, image, with_id.dump());
    ASSERT_TRUE(multipart) << httplib::to_string(multipart.error());
    ASSERT_EQ(multipart->status, 200) << multipart->body;
    Json answer = Json::parse(multipart->body);
    EXPECT_EQ(answer.begin().key(), "id");
    EXPECT_EQ(answer["id"], with_id["id"]);
    EXPECT_TRUE(answer.contains("timings_ms"));
    EXPECT_EQ(comparable(answer), expected) << "request " << i;

    Json body = requests[i];
    body["id"] = int(i);
    body["image_base64"] = base64(image);
    auto json = post_json(client, body);
    ASSERT_TRUE(json);
    ASSERT_EQ(json->status, 200) << json->body;
    EXPECT_EQ(Json::parse(json->body)["id"], int(i));
    EXPECT_EQ(comparable(Json::parse(json->body)), expected) << "request " << i;
  }
}

// camera_info instead of intrinsics, and several questions on one frame: {"id", "answers": [...]}
// in question order, each the answer of the separate request.
TEST(ServeApi, CameraInfoAndQuestionsOnOneFrame) {
  ServerProcess server({"--threads", "1"});
  auto client = server.client();
  const std::string image = read_file(demo_frame(0));
  Json body = {{"camera_info", demo_intrinsics()},
               {"questions", {{{"prompt", "Shake my right hand."}}, {{"keypoints", {"left_wrist"}}}, {{"keypoints", {"left_wrist"}}, {"options", {{"box", "on"}}}}}},
               {"image_base64", base64(image)},
               {"id", "q"}};
  auto reply = post_json(client, body);
  ASSERT_TRUE(reply);
  ASSERT_EQ(reply->status, 200) << reply->body;
  const Json answer = Json::parse(reply->body);
  EXPECT_EQ(answer["id"], "q");
  ASSERT_EQ(answer["answers"].size(), 3u);
  // A question's own options apply to it alone.
  EXPECT_FALSE(answer["answers"][2]["bbox"].is_null()) << answer["answers"][2];
  const std::vector<Json> separate = {good_request(), {{"intrinsics", demo_intrinsics()}, {"keypoints", {"left_wrist"}}}};
  for (size_t i = 0; i < 2; ++i) {
    Json a = comparable(answer["answers"][i]);
    EXPECT_EQ(answer["answers"][i]["question"], int(i));
    a.erase("question");
    a.erase("frame_reused");
    EXPECT_EQ(a, comparable(run_cli_json(demo_frame(0), separate[i]))) << i;
  }
  body["questions"] = Json::array();
  auto empty = post_json(client, body);
  ASSERT_TRUE(empty);
  EXPECT_EQ(empty->status, 400) << empty->body;
}

TEST(ServeApi, HealthModelAndMetrics) {
  ServerProcess server({"--threads", "1", "--parallel", "2", "--queue", "3"});
  auto client = server.client();
  auto health = client.Get("/health");
  ASSERT_TRUE(health);
  Json h = Json::parse(health->body);
  EXPECT_EQ(h["parallel"], 2);
  EXPECT_EQ(h["queue_capacity"], 3);
  EXPECT_EQ(h["queue_depth"], 0);
  EXPECT_EQ(h["model"], kDemoModel);

  auto model = client.Get("/v1/model");
  ASSERT_TRUE(model);
  Json m = Json::parse(model->body);
  EXPECT_EQ(m["config"]["architecture"], "Qwen3VLForConditionalGeneration");
  EXPECT_GT(m["tensors"].get<int>(), 10);

  ASSERT_EQ(post_multipart(client, read_file(demo_frame(0)), good_request().dump())->status, 200);
  auto metrics = client.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->get_header_value("Content-Type").rfind("text/plain", 0), 0u);
  const std::string& text = metrics->body;
  // Responses are counted once written, so the keypoint answer may not be counted yet.
  for (const char* line : {"# TYPE taihri_requests_total counter", "taihri_requests_total{status=\"200\"} ",
                           "# TYPE taihri_request_seconds histogram",
                           "taihri_request_seconds_bucket{stage=\"vision\",le=\"+Inf\"} 1",
                           "taihri_request_seconds_count{stage=\"request\"} 1", "taihri_model_runs_total 1",
                           "taihri_queue_depth 0", "taihri_parallel 2"}) {
    EXPECT_NE(text.find(line), std::string::npos) << line << "\n" << text;
  }
  EXPECT_EQ(text.find("taihri_generated_tokens_total 0\n"), std::string::npos);
}

// A PNG signature and an IHDR chunk declaring the given size: all a decoder needs to allocate.
std::string png_declaring(uint32_t width, uint32_t height) {
  std::string png = "\x89PNG\r\n\x1a\n";
  png += std::string("\0\0\0\x0dIHDR", 8);
  for (uint32_t v : {width, height}) {
    for (int s = 24; s >= 0; s -= 8) png += char((v >> s) & 0xFF);
  }
  png += std::string("\x08\x02\0\0\0\0\0\0\0", 9);  // 8-bit RGB, a CRC the sniffing never needs
  png += std::string(64, '\0');
  return png;
}

std::string webp_declaring(uint32_t width, uint32_t height) {
  std::string webp = "RIFF";
  webp += std::string("\x40\0\0\0", 4) + "WEBPVP8X" + std::string("\x0a\0\0\0", 4) + std::string(4, '\0');
  for (uint32_t v : {width - 1, height - 1}) {
    for (int s = 0; s < 24; s += 8) webp += char((v >> s) & 0xFF);
  }
  return webp + std::string(32, '\0');
}

struct BadRequest {
  std::string name;
  int status;
  std::function<httplib::Result(httplib::Client&)> send;
};

std::vector<BadRequest> bad_requests() {
  const std::string png = read_file(demo_frame(0));
  auto with = [png](std::function<void(Json&)> edit) {
    return [png, edit](httplib::Client& c) {
      Json body = good_request();
      body["image_base64"] = base64(png);
      edit(body);
      return post_json(c, body);
    };
  };
  auto raw_json = [](std::string text) {
    return [text](httplib::Client& c) { return c.Post("/v1/keypoints", text, "application/json"); };
  };
  auto image_bytes = [](std::string bytes) {
    return [bytes](httplib::Client& c) { return post_multipart(c, bytes, good_request().dump()); };
  };
  std::string deep(200, '[');
  return {
      {"malformed JSON", 400, raw_json("{\"intrinsics\": ")},
      {"JSON array instead of object", 400, raw_json("[1, 2]")},
      {"NaN intrinsics", 400, raw_json("{\"intrinsics\": {\"fx\": NaN, \"cx\": 1, \"cy\": 1}, \"prompt\": \"x\"}")},
      {"nested 200 deep", 400, raw_json(deep)},
      {"empty body", 400, raw_json("")},
      {"zero fx", 400, with([](Json& b) { b["intrinsics"]["fx"] = 0; })},
      {"negative fy", 400, with([](Json& b) { b["intrinsics"]["fy"] = -5; })},
      {"fx a string", 400, with([](Json& b) { b["intrinsics"]["fx"] = "976"; })},
      {"cx missing", 400, with([](Json& b) { b["intrinsics"].erase("cx"); })},
      {"intrinsics missing", 400, with([](Json& b) { b.erase("intrinsics"); })},
      {"intrinsics a list", 400, with([](Json& b) { b["intrinsics"] = {1, 2, 3}; })},
      {"unknown intrinsics key", 400, with([](Json& b) { b["intrinsics"]["k1"] = 0.1; })},
      {"unknown joint", 400, with([](Json& b) { b.erase("prompt"); b["keypoints"] = {"left_wrist", "nose"}; })},
      {"empty keypoints", 400, with([](Json& b) { b.erase("prompt"); b["keypoints"] = Json::array(); })},
      {"repeated joint", 400, with([](Json& b) { b.erase("prompt"); b["keypoints"] = {"head", "head"}; })},
      {"keypoints a string", 400, with([](Json& b) { b.erase("prompt"); b["keypoints"] = "head"; })},
      {"unknown task", 400, with([](Json& b) { b.erase("prompt"); b["task"] = "juggle"; })},
      {"empty prompt", 400, with([](Json& b) { b["prompt"] = "  "; })},
      {"prompt a number", 400, with([](Json& b) { b["prompt"] = 7; })},
      {"prompt and keypoints", 400, with([](Json& b) { b["keypoints"] = {"head"}; })},
      {"no instruction", 400, with([](Json& b) { b.erase("prompt"); })},
      {"unknown key", 400, with([](Json& b) { b["promt"] = "typo"; })},
      {"image path on the server", 400, with([](Json& b) { b["image"] = "/etc/passwd"; })},
      {"id an object", 400, with([](Json& b) { b["id"] = {{"a", 1}}; })},
      {"bad box option", 400, with([](Json& b) { b["options"] = {{"box", "maybe"}}; })},
      {"negative max_new_tokens", 400, with([](Json& b) { b["options"] = {{"max_new_tokens", -1}}; })},
      {"unknown option", 400, with([](Json& b) { b["options"] = {{"temperature", 0.7}}; })},
      {"extrinsics not rigid", 400, with([](Json& b) {
         b["extrinsics"] = {{2, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
       })},
      {"extrinsics 3x3", 400, with([](Json& b) { b["extrinsics"] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}; })},
      {"image_base64 missing", 400, with([](Json& b) { b.erase("image_base64"); })},
      {"image_base64 not base64", 400, with([](Json& b) { b["image_base64"] = "not base64!"; })},
      {"non-image bytes", 400, image_bytes("GIF89a this is not an image the server takes")},
      {"truncated PNG", 400, image_bytes(png.substr(0, png.size() / 2))},
      {"PNG header only", 400, image_bytes(png.substr(0, 12))},
      {"truncated JPEG", 400, image_bytes("\xFF\xD8\xFF\xE0\x00\x10JFIF")},
      {"PNG bomb 60000x60000", 413, image_bytes(png_declaring(60000, 60000))},
      {"WebP bomb 60000x60000", 413, image_bytes(webp_declaring(60000, 60000))},
      {"oversize body", 413,
       [](httplib::Client& c) { return c.Post("/v1/keypoints", std::string(3 << 20, 'x'), "application/json"); }},
      {"text/plain body", 415, [](httplib::Client& c) { return c.Post("/v1/keypoints", "hello", "text/plain"); }},
      {"bad multipart boundary", 400,
       [](httplib::Client& c) {
         return c.Post("/v1/keypoints", "--other\r\nContent-Disposition: form-data; name=\"image\"\r\n\r\nxx\r\n--other--\r\n",
                       "multipart/form-data; boundary=expected");
       }},
      {"multipart without image", 400,
       [](httplib::Client& c) {
         return c.Post("/v1/keypoints", httplib::MultipartFormDataItems{{"request", good_request().dump(), "", ""}});
       }},
      {"multipart without request", 400,
       [png](httplib::Client& c) {
         return c.Post("/v1/keypoints", httplib::MultipartFormDataItems{{"image", png, "f.png", "image/png"}});
       }},
      {"multipart unknown part", 400,
       [png](httplib::Client& c) {
         return c.Post("/v1/keypoints", httplib::MultipartFormDataItems{{"image", png, "f.png", "image/png"},
                                                                      {"request", good_request().dump(), "", ""},
                                                                      {"mask", "x", "", ""}});
       }},
      {"multipart image twice", 400,
       [png](httplib::Client& c) {
         return c.Post("/v1/keypoints", httplib::MultipartFormDataItems{{"image", png, "f.png", "image/png"},
                                                                      {"image", png, "g.png", "image/png"},
                                                                      {"request", good_request().dump(), "", ""}});
       }},
      {"GET /v1/keypoints", 405, [](httplib::Client& c) { return c.Get("/v1/keypoints"); }},
      {"DELETE /health", 405, [](httplib::Client& c) { return c.Delete("/health"); }},
      {"unknown path", 404, [](httplib::Client& c) { return c.Get("/v2/everything"); }},
  };
}

TEST(ServeApi, EveryBadRequestIsAJsonErrorAndTheServerStaysHealthy) {
  ServerProcess server({"--threads", "1", "--max-body-mb", "2"});
  auto client = server.client();
  const auto cases = bad_requests();
  ASSERT_GE(cases.size(), 30u);
  for (const BadRequest& bad : cases) {
    SCOPED_TRACE(bad.name);
    auto res = bad.send(client);
    ASSERT_TRUE(res) << httplib::to_string(res.error());
    EXPECT_EQ(res->status, bad.status) << res->body;
    EXPECT_EQ(res->get_header_value("Content-Type"), "application/json");
    Json body = Json::parse(res->body, nullptr, false);
    ASSERT_TRUE(body.is_object()) << res->body;
    EXPECT_FALSE(body["error"]["code"].get<std::string>().empty());
    EXPECT_FALSE(body["error"]["message"].get<std::string>().empty());
    expect_healthy(client);
  }
  auto good = post_multipart(client, read_file(demo_frame(0)), good_request().dump());
  ASSERT_TRUE(good);
  EXPECT_EQ(good->status, 200) << good->body;
}

TEST(ServeApi, MessagesNameTheProblem) {
  ServerProcess server({"--threads", "1"});
  auto client = server.client();
  Json body = good_request();
  body["image_base64"] = base64(read_file(demo_frame(0)));
  body["intrinsics"]["fx"] = -1;
  auto res = post_json(client, body);
  ASSERT_TRUE(res);
  Json error = Json::parse(res->body)["error"];
  EXPECT_EQ(error["code"], "invalid_request");
  EXPECT_NE(error["message"].get<std::string>().find("intrinsics"), std::string::npos) << error;
  auto bomb = post_multipart(client, png_declaring(60000, 60000), good_request().dump());
  ASSERT_TRUE(bomb);
  EXPECT_NE(bomb->body.find("60000x60000"), std::string::npos) << bomb->body;
}

TEST(ServeApi, ApiKeyIsRequiredEverywhereButHealth) {
  ServerProcess server({"--threads", "1", "--api-key", "s3cret-key"});
  auto client = server.client();
  expect_healthy(client);
  for (const httplib::Headers& headers : std::vector<httplib::Headers>{
           {}, {{"Authorization", "Bearer wrong"}}, {{"Authorization", "Bearer s3cret-ke"}}, {{"Authorization", "s3cret-key"}}}) {
    auto res = client.Get("/v1/model", headers);
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 401);
    EXPECT_EQ(Json::parse(res->body)["error"]["code"], "unauthorized");
    EXPECT_EQ(res->get_header_value("WWW-Authenticate"), "Bearer");
  }
  client.set_bearer_token_auth("s3cret-key");
  EXPECT_EQ(client.Get("/v1/model")->status, 200);
  EXPECT_EQ(client.Get("/metrics")->status, 200);
  EXPECT_EQ(post_multipart(client, read_file(demo_frame(0)), good_request().dump())->status, 200);
}

TEST(ServeApi, NonLoopbackHostNeedsAnApiKey) {
  std::string cmd = std::string(TAIHRI_CLI) + " serve --model " + kDemoModel + " --host 0.0.0.0 --port 0 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[256];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  int status = ::pclose(pipe);
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("--api-key"), std::string::npos) << output;
  EXPECT_EQ(output.find("listening"), std::string::npos) << output;
}

}  // namespace
}  // namespace taihri::serve_test
