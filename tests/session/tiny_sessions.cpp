#include "tiny_sessions.h"

#include <memory>
#include <opencv2/imgcodecs.hpp>

namespace taihri {

Session& stock_session() {
  static std::unique_ptr<Session> s = Session::open(TAIHRI_TINY_MODEL);
  return *s;
}

Session& taihri_vocab_session() {
  static std::unique_ptr<Session> s = Session::open(TAIHRI_TINY_TAIHRI_MODEL);
  return *s;
}

const RgbImage& image() {
  static RgbImage img = from_cv_mat(cv::imread(kImage, cv::IMREAD_UNCHANGED));
  return img;
}

Request small_request() {
  Request r;
  r.image = {image().pixels.data(), image().width, image().height, image().stride, ImageLayout::kRgb8};
  r.intrinsics = {500, 500, 160, 112};
  r.options.max_pixels = 100000;
  r.options.max_new_tokens = 200;
  return r;
}

}  // namespace taihri
