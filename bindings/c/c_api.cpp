// The C API over taihri::Session: every exception becomes a status code and a message.
#include "taihri/taihri_c.h"

#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "taihri/error.h"
#include "taihri/result_json.h"
#include "taihri/robot_frame.h"
#include "taihri/session.h"
#include "taihri/version.h"

struct taihri_session {
  std::unique_ptr<taihri::Session> session;
};

struct taihri_result {
  taihri::Result result;
  std::string json;
};

struct taihri_frame {
  std::shared_ptr<taihri::EncodedFrame> frame;
  const taihri_session* session = nullptr;
  int questions = 0;
};

namespace {

thread_local std::string last_error;

// The int a C caller stored in an enum field. C allows any int there, but loading a value outside
// the enumerators' range through the C++ enum type is undefined (UBSan flagged the test's 7).
template <class Enum>
int enum_field(const Enum& field) {
  static_assert(sizeof(Enum) == sizeof(int));
  int value;
  std::memcpy(&value, &field, sizeof value);
  return value;
}

template <class Fn>
taihri_status guarded(taihri_status on_error, Fn&& fn) {
  try {
    fn();
    return TAIHRI_OK;
  } catch (const taihri::Error& e) {
    last_error = e.what();
    return on_error;
  } catch (const std::bad_alloc&) {
    last_error = "out of memory";
    return TAIHRI_ERROR_OUT_OF_MEMORY;
  } catch (const std::exception& e) {
    last_error = std::string("internal error: ") + e.what();
    return TAIHRI_ERROR_INTERNAL;
  }
}

taihri_status invalid(const char* message) {
  last_error = message;
  return TAIHRI_ERROR_INVALID_ARGUMENT;
}

// The frame part of a request: the pixels, the intrinsics, and the options that shape the model
// input (crop).
taihri::Request frame_request(const taihri_image& image, const taihri_intrinsics& intrinsics,
                              const taihri_request& request) {
  taihri::Request r;
  r.image.data = image.data;
  r.image.width = image.width;
  r.image.height = image.height;
  r.image.stride = image.stride;
  switch (enum_field(image.layout)) {
    case TAIHRI_IMAGE_RGB8: r.image.layout = taihri::ImageLayout::kRgb8; break;
    case TAIHRI_IMAGE_RGBA8: r.image.layout = taihri::ImageLayout::kRgba8; break;
    case TAIHRI_IMAGE_BGR8: r.image.layout = taihri::ImageLayout::kBgr8; break;
    case TAIHRI_IMAGE_GRAY8: r.image.layout = taihri::ImageLayout::kGray8; break;
    default: throw taihri::Error("unknown image layout " + std::to_string(enum_field(image.layout)));
  }
  r.intrinsics = {intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy};
  r.options.crop = request.crop;
  return r;
}

// A question and how its answer's JSON is written (task, extrinsics).
struct Asked {
  taihri::Question question;
  taihri::ResultJsonOptions json;
};

Asked question_of(const taihri_request& request) {
  Asked asked;
  taihri::ResultJsonOptions& json = asked.json;
  json.indent = -1;
  if (request.task) json.task = &taihri::find_task(request.task);
  if (request.extrinsics) {
    taihri::RigidTransform transform;
    for (int i = 0; i < 16; ++i) transform.m[size_t(i / 4)][size_t(i % 4)] = request.extrinsics[i];
    taihri::validate_rigid(transform);
    json.extrinsics = transform;
  }
  taihri::Question& q = asked.question;
  if (request.instruction && request.keypoints) throw taihri::Error("give either an instruction or keypoints");
  if (request.instruction) q.instruction = request.instruction;
  const auto request_joints = [&](const std::vector<int>& ids) {
    for (int id : ids) q.joints.emplace_back(taihri::kJointNames[size_t(id)]);
  };
  if (request.keypoints) {
    request_joints(taihri::parse_joint_list(request.keypoints));
  } else if (!request.instruction && json.task) {
    request_joints(json.task->joints);
  }
  if (!request.instruction && q.joints.empty()) throw taihri::Error("give an instruction, keypoints or a task");
  taihri::RequestOptions& o = q.options;
  switch (enum_field(request.box)) {
    case TAIHRI_BOX_OPTIONAL: o.box = taihri::BoxMode::kOptional; break;
    case TAIHRI_BOX_ON: o.box = taihri::BoxMode::kOn; break;
    case TAIHRI_BOX_OFF: o.box = taihri::BoxMode::kOff; break;
    default: throw taihri::Error("unknown box mode " + std::to_string(enum_field(request.box)));
  }
  o.max_new_tokens = request.max_new_tokens;
  o.repetition_penalty = request.repetition_penalty;
  o.crop = request.crop;
  o.any_order = request.any_order != 0;
  switch (enum_field(request.bin_decoding)) {
    case TAIHRI_BINS_MODEL_DEFAULT: o.bin_decoding = taihri::BinDecoding::kModelDefault; break;
    case TAIHRI_BINS_ARGMAX: o.bin_decoding = taihri::BinDecoding::kArgmax; break;
    case TAIHRI_BINS_MEDIAN: o.bin_decoding = taihri::BinDecoding::kMedian; break;
    default: throw taihri::Error("unknown bin decoding " + std::to_string(enum_field(request.bin_decoding)));
  }
  return asked;
}

}  // namespace

extern "C" {

void taihri_request_init(taihri_request* request) {
  if (!request) return;
  *request = taihri_request{};
  request->box = TAIHRI_BOX_OPTIONAL;
  request->repetition_penalty = -1;
}

taihri_status taihri_session_open(const char* model_path, int threads, taihri_session** out) {
  if (!model_path || !out) return invalid("taihri_session_open: null argument");
  *out = nullptr;
  return guarded(TAIHRI_ERROR_MODEL, [&] {
    taihri::SessionOptions options;
    options.threads = threads;
    auto s = std::make_unique<taihri_session>();
    s->session = taihri::Session::open(model_path, options);
    *out = s.release();
  });
}

void taihri_session_close(taihri_session* session) { delete session; }

taihri_status taihri_run(taihri_session* session, const taihri_image* image, const taihri_intrinsics* intrinsics,
                         const taihri_request* request, taihri_result** out) {
  if (!session || !image || !intrinsics || !request || !out) return invalid("taihri_run: null argument");
  *out = nullptr;
  return guarded(TAIHRI_ERROR_INVALID_ARGUMENT, [&] {
    taihri::Request r = frame_request(*image, *intrinsics, *request);
    const Asked asked = question_of(*request);
    r.instruction = asked.question.instruction;
    r.joints = asked.question.joints;
    r.options = asked.question.options;
    auto result = std::make_unique<taihri_result>();
    result->result = session->session->run(r);
    result->json = taihri::result_to_json(result->result, asked.json);
    *out = result.release();
  });
}

taihri_status taihri_encode_frame(taihri_session* session, const taihri_image* image,
                                  const taihri_intrinsics* intrinsics, const taihri_request* request,
                                  taihri_frame** out) {
  if (!session || !image || !intrinsics || !out) return invalid("taihri_encode_frame: null argument");
  *out = nullptr;
  return guarded(TAIHRI_ERROR_INVALID_ARGUMENT, [&] {
    taihri_request defaults;
    taihri_request_init(&defaults);
    auto frame = std::make_unique<taihri_frame>();
    frame->frame = session->session->encode_frame(frame_request(*image, *intrinsics, request ? *request : defaults));
    frame->session = session;
    *out = frame.release();
  });
}

taihri_status taihri_ask(taihri_session* session, taihri_frame* frame, const taihri_request* request,
                         taihri_result** out) {
  if (!session || !frame || !request || !out) return invalid("taihri_ask: null argument");
  *out = nullptr;
  if (frame->session != session) return invalid("taihri_ask: the frame was encoded by another session");
  return guarded(TAIHRI_ERROR_INVALID_ARGUMENT, [&] {
    Asked asked = question_of(*request);
    auto result = std::make_unique<taihri_result>();
    result->result = session->session->ask(*frame->frame, asked.question);
    asked.json.question = frame->questions++;
    result->json = taihri::result_to_json(result->result, asked.json);
    *out = result.release();
  });
}

void taihri_frame_free(taihri_frame* frame) { delete frame; }

void taihri_result_free(taihri_result* result) { delete result; }

const char* taihri_result_json(const taihri_result* result) { return result ? result->json.c_str() : ""; }

const char* taihri_result_raw_text(const taihri_result* result) {
  return result ? result->result.keypoints.raw_text.c_str() : "";
}

int taihri_result_joint_count(const taihri_result* result) {
  return result ? int(result->result.keypoints.keypoints_2d.size()) : 0;
}

taihri_status taihri_result_joint(const taihri_result* result, int i, const char** name, double uv[2], double xyz[3],
                                  int* visible_2d, int* visible_3d) {
  if (!result) return invalid("taihri_result_joint: null result");
  const auto& k = result->result.keypoints;
  if (i < 0 || size_t(i) >= k.keypoints_2d.size()) return invalid("taihri_result_joint: index out of range");
  const auto& p2 = k.keypoints_2d[size_t(i)];
  const auto& p3 = k.keypoints_3d[size_t(i)];
  if (name) *name = p2.name.c_str();
  if (uv) uv[0] = p2.u, uv[1] = p2.v;
  if (xyz) xyz[0] = p3.x, xyz[1] = p3.y, xyz[2] = p3.z;
  if (visible_2d) *visible_2d = p2.visible;
  if (visible_3d) *visible_3d = p3.visible;
  return TAIHRI_OK;
}

taihri_status taihri_result_joint_confidence(const taihri_result* result, int i, taihri_confidence* out) {
  if (!result || !out) return invalid("taihri_result_joint_confidence: null argument");
  const auto& confidence = result->result.keypoints.confidence;
  if (i < 0 || size_t(i) >= confidence.size()) return invalid("taihri_result_joint_confidence: index out of range");
  const taihri::JointConfidence& c = confidence[size_t(i)];
  out->has_distributions = c.has_distributions;
  for (size_t a = 0; a < 2; ++a) out->std_px[a] = c.std_px[a];
  for (size_t a = 0; a < 3; ++a) out->std_m[a] = c.std_m[a];
  out->mass_5 = c.mass_5;
  out->at_border = c.at_border;
  out->in_frame = c.in_frame;
  return TAIHRI_OK;
}

int taihri_result_box(const taihri_result* result, double box[4]) {
  if (!result || !result->result.keypoints.box) return 0;
  const auto& b = *result->result.keypoints.box;
  if (box) box[0] = b.x0, box[1] = b.y0, box[2] = b.x1, box[3] = b.y1;
  return 1;
}

double taihri_result_total_ms(const taihri_result* result) { return result ? result->result.timings.total_ms : 0; }

const char* taihri_last_error(void) { return last_error.c_str(); }

const char* taihri_version(void) { return TAIHRI_VERSION_STRING; }

}  // extern "C"
