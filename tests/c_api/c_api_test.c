/* The C API from plain C: open a model, run a request on a synthetic frame, read the joints,
 * and check that bad arguments come back as status codes with a message. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "taihri/taihri_c.h"
#include "taihri/version.h"

static int failures = 0;
#define CHECK(cond)                                                   \
  do {                                                                \
    if (!(cond)) {                                                    \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                     \
    }                                                                 \
  } while (0)

int main(int argc, char** argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: taihri_c_api_test model.taihri\n");
    return 2;
  }
  /* The library and the headers it was built with are one version, "major.minor.patch". */
  CHECK(strcmp(taihri_version(), TAIHRI_VERSION_STRING) == 0);
  int major = -1, minor = -1, patch = -1;
  CHECK(sscanf(taihri_version(), "%d.%d.%d", &major, &minor, &patch) == 3);
  CHECK(major == TAIHRI_VERSION_MAJOR && minor == TAIHRI_VERSION_MINOR && patch == TAIHRI_VERSION_PATCH);

  taihri_session* session = NULL;
  CHECK(taihri_session_open("/nonexistent.taihri", 1, &session) == TAIHRI_ERROR_MODEL);
  CHECK(session == NULL);
  CHECK(strlen(taihri_last_error()) > 0);
  CHECK(taihri_session_open(NULL, 1, &session) == TAIHRI_ERROR_INVALID_ARGUMENT);
  if (taihri_session_open(argv[1], 1, &session) != TAIHRI_OK) {
    fprintf(stderr, "open failed: %s\n", taihri_last_error());
    return 1;
  }

  enum { W = 160, H = 120 };
  static uint8_t pixels[H][W][3];
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      pixels[y][x][0] = (uint8_t)(x * 255 / W);
      pixels[y][x][1] = (uint8_t)(y * 255 / H);
      pixels[y][x][2] = (uint8_t)((x + y) & 0xFF);
    }
  taihri_image image = {&pixels[0][0][0], W, H, 0, TAIHRI_IMAGE_RGB8};
  taihri_intrinsics k = {400, 400, 80, 60};
  taihri_request request;
  taihri_request_init(&request);
  request.keypoints = "right_shoulder,right_elbow,right_wrist";
  request.max_new_tokens = 200;

  taihri_result* result = NULL;
  taihri_status st = taihri_run(session, &image, &k, &request, &result);
  CHECK(st == TAIHRI_OK);
  if (st != TAIHRI_OK) fprintf(stderr, "run failed: %s\n", taihri_last_error());
  if (result) {
    CHECK(taihri_result_joint_count(result) == 3);
    const char* name = NULL;
    double uv[2], xyz[3];
    int v2 = 0, v3 = 0;
    CHECK(taihri_result_joint(result, 2, &name, uv, xyz, &v2, &v3) == TAIHRI_OK);
    CHECK(name && strcmp(name, "right_wrist") == 0);
    CHECK(v2 == 1 && v3 == 1);
    CHECK(xyz[2] >= 0 && xyz[2] <= 4 && isfinite(uv[0]));
    CHECK(taihri_result_joint(result, 3, &name, uv, xyz, &v2, &v3) == TAIHRI_ERROR_INVALID_ARGUMENT);
    taihri_confidence confidence;
    CHECK(taihri_result_joint_confidence(result, 2, &confidence) == TAIHRI_OK);
    CHECK(confidence.has_distributions == 1);
    CHECK(confidence.mass_5 > 0 && confidence.mass_5 <= 1);
    CHECK(confidence.std_px[0] >= 0 && confidence.std_m[2] >= 0 && isfinite(confidence.std_m[2]));
    CHECK(taihri_result_joint_confidence(result, 3, &confidence) == TAIHRI_ERROR_INVALID_ARGUMENT);
    CHECK(taihri_result_joint_confidence(result, 0, NULL) == TAIHRI_ERROR_INVALID_ARGUMENT);
    CHECK(strstr(taihri_result_json(result), "\"keypoints_3d\"") != NULL);
    CHECK(strstr(taihri_result_json(result), "\"mass_5\"") != NULL);
    CHECK(strstr(taihri_result_json(result), "\"runtime\":{\"version\":\"" TAIHRI_VERSION_STRING "\",\"model\":{\"file\":\"") != NULL);
    CHECK(strstr(taihri_result_raw_text(result), "<|kpt3d_end|>") != NULL);
    CHECK(taihri_result_total_ms(result) > 0);
    taihri_result_free(result);
  }

  taihri_intrinsics bad_k = {0, 400, 80, 60};
  result = NULL;
  CHECK(taihri_run(session, &image, &bad_k, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  CHECK(result == NULL);
  CHECK(strstr(taihri_last_error(), "f") != NULL);
  request.bin_decoding = TAIHRI_BINS_MEDIAN;
  CHECK(taihri_run(session, &image, &k, &request, &result) == TAIHRI_OK);
  if (result) {
    CHECK(taihri_result_joint_count(result) == 3);
    taihri_result_free(result);
    result = NULL;
  }
  request.bin_decoding = (taihri_bin_decoding)7;
  CHECK(taihri_run(session, &image, &k, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  CHECK(strstr(taihri_last_error(), "bin decoding") != NULL);
  request.bin_decoding = TAIHRI_BINS_MODEL_DEFAULT;
  request.keypoints = "right_tail";
  CHECK(taihri_run(session, &image, &k, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  request.keypoints = NULL;
  CHECK(taihri_run(session, &image, &k, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  CHECK(taihri_run(session, NULL, &k, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);

  /* A task alone requests its joints; with extrinsics the JSON carries the robot frame. */
  const double camera_to_base[16] = {0, 0, 1, 0.1, -1, 0, 0, 0, 0, -1, 0, 1.2, 0, 0, 0, 1};
  request.task = "hand_shake";
  request.extrinsics = camera_to_base;
  CHECK(taihri_run(session, &image, &k, &request, &result) == TAIHRI_OK);
  if (result) {
    const char* json = taihri_result_json(result);
    CHECK(strstr(json, "\"task\"") != NULL);
    CHECK(strstr(json, "\"keypoints_robot\"") != NULL);
    CHECK(strstr(json, "\"prefill\"") != NULL);
    CHECK(taihri_result_joint_count(result) > 0);
    taihri_result_free(result);
    result = NULL;
  }
  request.task = "juggling";
  CHECK(taihri_run(session, &image, &k, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  CHECK(strstr(taihri_last_error(), "juggling") != NULL);
  request.task = "hand_shake";
  const double scaled[16] = {2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1};
  request.extrinsics = scaled;
  CHECK(taihri_run(session, &image, &k, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  CHECK(result == NULL);

  /* Two questions on one encoded frame answer as separate runs. */
  request.task = NULL;
  request.extrinsics = NULL;
  const char* lists[2] = {"right_shoulder,right_elbow,right_wrist", "left_wrist"};
  taihri_frame* frame = NULL;
  CHECK(taihri_encode_frame(session, &image, &k, NULL, &frame) == TAIHRI_OK);
  for (int q = 0; q < 2 && frame; ++q) {
    request.keypoints = lists[q];
    taihri_result* separate = NULL;
    taihri_result* asked = NULL;
    CHECK(taihri_run(session, &image, &k, &request, &separate) == TAIHRI_OK);
    CHECK(taihri_ask(session, frame, &request, &asked) == TAIHRI_OK);
    if (separate && asked) {
      CHECK(strcmp(taihri_result_raw_text(separate), taihri_result_raw_text(asked)) == 0);
      CHECK(strstr(taihri_result_json(asked), q ? "\"frame_reused\":true" : "\"frame_reused\":false") != NULL);
      CHECK(strstr(taihri_result_json(asked), q ? "\"question\":1" : "\"question\":0") != NULL);
    }
    taihri_result_free(separate);
    taihri_result_free(asked);
  }
  taihri_session* other = NULL;
  CHECK(taihri_session_open(argv[1], 1, &other) == TAIHRI_OK);
  result = NULL;
  CHECK(taihri_ask(other, frame, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  CHECK(result == NULL);
  CHECK(taihri_ask(session, NULL, &request, &result) == TAIHRI_ERROR_INVALID_ARGUMENT);
  taihri_frame_free(frame);
  taihri_session_close(other);

  taihri_session_close(session);
  if (failures) {
    fprintf(stderr, "%d check(s) failed\n", failures);
    return 1;
  }
  printf("c api: all checks passed\n");
  return 0;
}
