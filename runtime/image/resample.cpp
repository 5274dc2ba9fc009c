#include "runtime/image/resample.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include "taihri/error.h"

namespace taihri {

namespace {

// Pillow's PRECISION_BITS: 8 bits for the result, 2 spare bits because partial sums of a filter
// with negative lobes can leave [0, 1].
constexpr int kPrecisionBits = 32 - 8 - 2;

double bicubic_filter(double x) {
  constexpr double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
  if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
  return 0.0;
}

double sinc_filter(double x) {
  if (x == 0.0) return 1.0;
  x = x * std::numbers::pi;
  return std::sin(x) / x;
}

double lanczos_filter(double x) {
  if (-3.0 <= x && x < 3.0) return sinc_filter(x) * sinc_filter(x / 3);
  return 0.0;
}

struct Filter {
  double (*weight)(double);
  double support;
};

Filter filter_of(ResampleFilter filter) {
  switch (filter) {
    case ResampleFilter::Bicubic: return {bicubic_filter, 2.0};
    case ResampleFilter::Lanczos: return {lanczos_filter, 3.0};
  }
  throw Error("unknown resample filter " + std::to_string(static_cast<int>(filter)));
}

// One axis of the resize: for output index i, inputs first[i] .. first[i] + count[i] - 1 with
// fixed-point weights weights[i * taps ...].
struct AxisCoefficients {
  int taps = 0;
  std::vector<int> first;
  std::vector<int> count;
  std::vector<int32_t> weights;
};

// Pillow's precompute_coeffs followed by normalize_coeffs_8bpc, for the box [0, in_size).
AxisCoefficients precompute_coefficients(int in_size, int out_size, const Filter& filter) {
  const double scale = static_cast<double>(in_size) / out_size;
  const double filterscale = scale < 1.0 ? 1.0 : scale;
  const double support = filter.support * filterscale;
  AxisCoefficients axis;
  axis.taps = static_cast<int>(std::ceil(support)) * 2 + 1;
  axis.first.resize(out_size);
  axis.count.resize(out_size);
  axis.weights.assign(static_cast<size_t>(out_size) * axis.taps, 0);
  std::vector<double> k(axis.taps);
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = (xx + 0.5) * scale;
    const double ss = 1.0 / filterscale;
    // Truncation after + 0.5 is Pillow's rounding of the window ends (both are non-negative
    // except near the left edge, where the clamp to 0 makes the difference moot).
    const int xmin = std::max(static_cast<int>(center - support + 0.5), 0);
    const int xmax = std::min(static_cast<int>(center + support + 0.5), in_size) - xmin;
    double ww = 0.0;
    for (int x = 0; x < xmax; ++x) {
      const double w = filter.weight((x + xmin - center + 0.5) * ss);
      k[x] = w;
      ww += w;
    }
    int32_t* fixed = &axis.weights[static_cast<size_t>(xx) * axis.taps];
    for (int x = 0; x < xmax; ++x) {
      const double normalised = ww != 0.0 ? k[x] / ww : k[x];
      fixed[x] = normalised < 0 ? static_cast<int32_t>(-0.5 + normalised * (1 << kPrecisionBits))
                                : static_cast<int32_t>(0.5 + normalised * (1 << kPrecisionBits));
    }
    axis.first[xx] = xmin;
    axis.count[xx] = xmax;
  }
  return axis;
}

uint8_t clip8(int32_t sum) {
  return static_cast<uint8_t>(std::clamp(sum >> kPrecisionBits, 0, 255));
}

// Rows [row_offset, row_offset + out.height) of `in`, resampled horizontally into `out`.
void resample_horizontal(const RgbImage& in, int row_offset, const AxisCoefficients& axis,
                         RgbImage& out) {
  for (int yy = 0; yy < out.height; ++yy) {
    const uint8_t* src = in.row(yy + row_offset);
    uint8_t* dst = out.row(yy);
    for (int xx = 0; xx < out.width; ++xx) {
      const int32_t* k = &axis.weights[static_cast<size_t>(xx) * axis.taps];
      const uint8_t* px = src + static_cast<size_t>(axis.first[xx]) * 3;
      int32_t s0 = 1 << (kPrecisionBits - 1), s1 = s0, s2 = s0;
      for (int x = 0; x < axis.count[xx]; ++x) {
        s0 += px[3 * x + 0] * k[x];
        s1 += px[3 * x + 1] * k[x];
        s2 += px[3 * x + 2] * k[x];
      }
      dst[3 * xx + 0] = clip8(s0);
      dst[3 * xx + 1] = clip8(s1);
      dst[3 * xx + 2] = clip8(s2);
    }
  }
}

// `axis.first` is relative to row `row_offset` of `in`.
void resample_vertical(const RgbImage& in, int row_offset, const AxisCoefficients& axis,
                       RgbImage& out) {
  const size_t row_bytes = static_cast<size_t>(out.width) * 3;
  std::vector<int32_t> sums(row_bytes);
  for (int yy = 0; yy < out.height; ++yy) {
    const int32_t* k = &axis.weights[static_cast<size_t>(yy) * axis.taps];
    std::fill(sums.begin(), sums.end(), 1 << (kPrecisionBits - 1));
    // Accumulating whole rows in the same tap order gives the same integer sums as Pillow's
    // per-pixel loop while reading the input sequentially.
    for (int y = 0; y < axis.count[yy]; ++y) {
      const uint8_t* src = in.row(axis.first[yy] + row_offset + y);
      const int32_t weight = k[y];
      for (size_t i = 0; i < row_bytes; ++i) sums[i] += src[i] * weight;
    }
    uint8_t* dst = out.row(yy);
    for (size_t i = 0; i < row_bytes; ++i) dst[i] = clip8(sums[i]);
  }
}

}  // namespace

ResampleFilter parse_resample_filter(std::string_view name) {
  if (name == "bicubic") return ResampleFilter::Bicubic;
  if (name == "lanczos") return ResampleFilter::Lanczos;
  throw Error("unknown resample filter '" + std::string(name) + "' (expected bicubic or lanczos)");
}

std::string_view resample_filter_name(ResampleFilter filter) {
  switch (filter) {
    case ResampleFilter::Bicubic: return "bicubic";
    case ResampleFilter::Lanczos: return "lanczos";
  }
  throw Error("unknown resample filter " + std::to_string(static_cast<int>(filter)));
}

RgbImage resize(const RgbImage& image, int width, int height, ResampleFilter filter) {
  if (image.width <= 0 || image.height <= 0) throw Error("cannot resize an empty image");
  if (width == image.width && height == image.height) {
    return crop(image, CropRect{0, 0, width, height});
  }
  RgbImage out = RgbImage::zeros(width, height);
  const Filter f = filter_of(filter);
  const bool need_horizontal = width != image.width;
  const bool need_vertical = height != image.height;
  const AxisCoefficients horizontal = precompute_coefficients(image.width, width, f);
  const AxisCoefficients vertical = precompute_coefficients(image.height, height, f);
  if (!need_vertical) {
    resample_horizontal(image, 0, horizontal, out);
    return out;
  }
  if (!need_horizontal) {
    resample_vertical(image, 0, vertical, out);
    return out;
  }
  // The horizontal pass only covers the rows the vertical pass will read.
  const int first_row = vertical.first.front();
  const int last_row = vertical.first.back() + vertical.count.back();
  RgbImage between = RgbImage::zeros(width, last_row - first_row);
  resample_horizontal(image, first_row, horizontal, between);
  resample_vertical(between, -first_row, vertical, out);
  return out;
}

}  // namespace taihri
