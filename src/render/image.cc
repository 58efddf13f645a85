#include "render/image.h"

#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include <cmath>
#include <map>
#include <mutex>

#include "core/error.h"
#include "core/io.h"

namespace rcvs::render {

double Image::MeanGray() const {
  if (data.empty()) return 0.0;
  double s = 0.0;
  for (auto b : data) s += b;
  return s / static_cast<double>(data.size());
}

namespace {
void AppendBytes(void* context, void* bytes, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(bytes), static_cast<size_t>(size));
}
}  // namespace

std::string EncodePng(const Image& image) {
  RCVS_DEMAND(image.width > 0 && image.height > 0 &&
              image.data.size() == 3u * static_cast<size_t>(image.width) * image.height);
  std::string out;
  if (!stbi_write_png_to_func(AppendBytes, &out, image.width, image.height, 3, image.data.data(), 3 * image.width)) {
    throw RunError("EncodePng: stb_image_write failed");
  }
  return out;
}

Image DecodeImage(const std::string& bytes, const std::string& source) {
  int w = 0, h = 0, n = 0;
  unsigned char* px = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(bytes.data()),
                                            static_cast<int>(bytes.size()), &w, &h, &n, 3);
  if (px == nullptr) throw InputError(source + ": cannot decode image (" + stbi_failure_reason() + ")");
  Image img;
  img.width = w;
  img.height = h;
  img.data.assign(px, px + 3 * static_cast<size_t>(w) * h);
  stbi_image_free(px);
  return img;
}

std::shared_ptr<const EarthTexture> EarthTexture::Load(const std::string& path) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const EarthTexture>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(path);
  if (it != cache.end()) return it->second;
  auto tex = FromImage(DecodeImage(ReadFile(path, "texture"), path));
  cache.emplace(path, tex);
  return tex;
}

std::shared_ptr<const EarthTexture> EarthTexture::FromImage(const Image& img) {
  std::vector<float> rgb(img.data.size());
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = img.data[i] / 255.0f;
  return std::make_shared<const EarthTexture>(img.width, img.height, std::move(rgb));
}

EarthTexture::EarthTexture(int width, int height, std::vector<float> rgb)
    : width_(width), height_(height), rgb_(std::move(rgb)) {
  RCVS_DEMAND(width_ > 0 && height_ > 0 && rgb_.size() == 3u * static_cast<size_t>(width_) * height_);
}

void EarthTexture::Sample(double lon_rad, double lat_rad, float out[3]) const {
  // Texel centres at x = (lon + π)/(2π) W − ½, y = (π/2 − lat)/π H − ½.
  const double x = (lon_rad + M_PI) / (2.0 * M_PI) * width_ - 0.5;
  const double y = std::clamp((0.5 * M_PI - lat_rad) / M_PI * height_ - 0.5, 0.0, height_ - 1.0);
  Bilinear(x, y, false, out);
}

void EarthTexture::SampleUv(double s, double t, float out[3]) const {
  Bilinear(s * width_ - 0.5, (1.0 - t) * height_ - 0.5, true, out);
}

void EarthTexture::Bilinear(double x, double y, bool wrap_y, float out[3]) const {
  const double xf = std::floor(x), yf = std::floor(y);
  const double ax = x - xf, ay = y - yf;
  auto wrap = [](long i, int n) { return static_cast<int>(((i % n) + n) % n); };
  const int x0 = wrap(static_cast<long>(xf), width_), x1 = wrap(static_cast<long>(xf) + 1, width_);
  int y0 = static_cast<int>(yf), y1 = std::min(y0 + 1, height_ - 1);
  if (wrap_y) {
    y0 = wrap(static_cast<long>(yf), height_);
    y1 = wrap(static_cast<long>(yf) + 1, height_);
  }
  for (int c = 0; c < 3; ++c) {
    auto t = [&](int xx, int yy) { return rgb_[3 * (static_cast<size_t>(yy) * width_ + xx) + c]; };
    out[c] = static_cast<float>((1 - ay) * ((1 - ax) * t(x0, y0) + ax * t(x1, y0)) +
                                ay * ((1 - ax) * t(x0, y1) + ax * t(x1, y1)));
  }
}

}  // namespace rcvs::render
