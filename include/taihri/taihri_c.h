/* C API of taihri.cpp: opaque handles, status codes and a per-thread error message, for Python
 * (ctypes), ROS nodes and other languages. Thread rules are those of taihri::Session
 * (include/taihri/session.h): calls on one session are serialised; sessions are independent.
 * Every function that can fail returns a taihri_status; on failure taihri_last_error() gives a
 * one-line message that stays valid until the next failing call on the same thread. */
#ifndef TAIHRI_TAIHRI_C_H
#define TAIHRI_TAIHRI_C_H

#include <stddef.h>
#include <stdint.h>

#if defined(__GNUC__)
#define TAIHRI_C_API __attribute__((visibility("default")))
#else
#define TAIHRI_C_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
  TAIHRI_OK = 0,
  TAIHRI_ERROR_INVALID_ARGUMENT = 1, /* a null pointer, bad image, intrinsics, joint or prompt */
  TAIHRI_ERROR_MODEL = 2,            /* the model file is missing, corrupt or unsupported */
  TAIHRI_ERROR_OUT_OF_MEMORY = 3,
  TAIHRI_ERROR_INTERNAL = 4
} taihri_status;

typedef struct taihri_session taihri_session;
typedef struct taihri_result taihri_result;
typedef struct taihri_frame taihri_frame;

typedef enum { TAIHRI_IMAGE_RGB8 = 0, TAIHRI_IMAGE_RGBA8 = 1, TAIHRI_IMAGE_BGR8 = 2, TAIHRI_IMAGE_GRAY8 = 3 } taihri_image_layout;
typedef enum { TAIHRI_BOX_OPTIONAL = 0, TAIHRI_BOX_ON = 1, TAIHRI_BOX_OFF = 2 } taihri_box_mode;
/* How a coordinate bin is chosen (taihri::BinDecoding; docs/grammar.md, "Bin decoding"). */
typedef enum { TAIHRI_BINS_MODEL_DEFAULT = 0, TAIHRI_BINS_ARGMAX = 1, TAIHRI_BINS_MEDIAN = 2 } taihri_bin_decoding;

typedef struct {
  const uint8_t* data;
  int width, height;
  size_t stride; /* bytes per row; 0: tightly packed */
  taihri_image_layout layout;
} taihri_image;

typedef struct {
  double fx, fy, cx, cy;
} taihri_intrinsics;

typedef struct {
  const char* instruction; /* free text or the keypoint-list template; NULL when keypoints is set */
  const char* keypoints;   /* "left_shoulder,left_elbow"; NULL when instruction is set */
  taihri_box_mode box;
  int max_new_tokens;        /* 0: the model's default */
  double repetition_penalty; /* < 0: the model's default */
  int crop;                  /* 0: no crop */
  int any_order;             /* requested joints in any order */
  taihri_bin_decoding bin_decoding;
  /* An interaction task (`taihri run --task`: hand_shake, hug, ...): its joints are requested
   * when neither instruction nor keypoints is set, and the JSON gains "task". NULL: none. */
  const char* task;
  /* The camera-to-base transform of `--extrinsics`, 16 doubles, row-major 4x4 in metres; the
   * JSON gains keypoints_robot. NULL: none. */
  const double* extrinsics;
} taihri_request;

/* Fills *request with the defaults (box optional, model defaults, no crop). */
TAIHRI_C_API void taihri_request_init(taihri_request* request);

/* threads: 0 = physical cores. */
TAIHRI_C_API taihri_status taihri_session_open(const char* model_path, int threads, taihri_session** out);
TAIHRI_C_API void taihri_session_close(taihri_session* session);

TAIHRI_C_API taihri_status taihri_run(taihri_session* session, const taihri_image* image, const taihri_intrinsics* intrinsics,
                         const taihri_request* request, taihri_result** out);
TAIHRI_C_API void taihri_result_free(taihri_result* result);

/* Several questions on one frame: taihri_encode_frame runs the vision encoder and the prompt up
 * to the image once (request: its crop; NULL for none), taihri_ask answers one question about it
 * (the request's instruction, keypoints, task and options; its crop is the frame's), token for
 * token as taihri_run would. The JSON of an ask adds "question" (0, 1, ... per frame) and
 * "frame_reused". A frame belongs to the session that encoded it. */
TAIHRI_C_API taihri_status taihri_encode_frame(taihri_session* session, const taihri_image* image,
                                               const taihri_intrinsics* intrinsics, const taihri_request* request,
                                               taihri_frame** out);
TAIHRI_C_API taihri_status taihri_ask(taihri_session* session, taihri_frame* frame, const taihri_request* request,
                                      taihri_result** out);
TAIHRI_C_API void taihri_frame_free(taihri_frame* frame);

/* The result JSON `taihri run --json` writes for the same image and request, on one line and
 * without "image" (docs/json-schema.md); owned by the result. */
TAIHRI_C_API const char* taihri_result_json(const taihri_result* result);
TAIHRI_C_API const char* taihri_result_raw_text(const taihri_result* result);
TAIHRI_C_API int taihri_result_joint_count(const taihri_result* result);
/* Joint i (0 <= i < count): its name (owned by the result), pixel (u, v) in the original image,
 * camera-frame metres (x, y, z) and visibility flags (0 or 1). */
TAIHRI_C_API taihri_status taihri_result_joint(const taihri_result* result, int i, const char** name, double uv[2], double xyz[3],
                                  int* visible_2d, int* visible_3d);
/* How far to trust joint i (taihri::JointConfidence; docs/json-schema.md, "confidence"). */
typedef struct {
  int has_distributions; /* 0: std_px, std_m and mass_5 are unknown (0), e.g. free-text decoding */
  double std_px[2];      /* standard deviation of u, v in original-image pixels */
  double std_m[3];       /* of x, y, z in metres */
  double mass_5;         /* smallest probability within +-5 bins of a written bin, over the coordinates */
  int at_border;         /* a written bin is 0 or 999 */
  int in_frame;          /* the 2D point, and the 3D point's projection, inside the original image */
} taihri_confidence;
TAIHRI_C_API taihri_status taihri_result_joint_confidence(const taihri_result* result, int i, taihri_confidence* out);
/* 1 and the box in original-image pixels when the answer has one, else 0. */
TAIHRI_C_API int taihri_result_box(const taihri_result* result, double box[4]);
TAIHRI_C_API double taihri_result_total_ms(const taihri_result* result);

TAIHRI_C_API const char* taihri_last_error(void);

/* The library's version, "major.minor.patch" (the project version; the SONAME is
 * libtaihri.so.<major>). Also in every result JSON as runtime.version. */
TAIHRI_C_API const char* taihri_version(void);

#ifdef __cplusplus
}
#endif

#endif /* TAIHRI_TAIHRI_C_H */
