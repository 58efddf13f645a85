// 8-bit RGB images, PNG encoding and the equirectangular Earth texture (libstb).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rcvs::render {

/// Row-major 8-bit RGB image: pixel (u, v) channel c is data[3 (v W + u) + c].
struct Image {
  int width = 0;   ///< [px]
  int height = 0;  ///< [px]
  std::vector<std::uint8_t> data;

  std::uint8_t at(int u, int v, int c) const { return data[3 * (static_cast<size_t>(v) * width + u) + c]; }
  /// Mean of the three channels of pixel (u, v).
  double Gray(int u, int v) const { return (at(u, v, 0) + at(u, v, 1) + at(u, v, 2)) / 3.0; }
  double MeanGray() const;
};

/// PNG bytes of an image (deterministic for given pixels).
std::string EncodePng(const Image& image);
/// Decodes PNG (or JPEG) bytes to RGB; throws InputError naming `source` on failure.
Image DecodeImage(const std::string& bytes, const std::string& source);

/// Linear-ish RGB reflectance texture in [0, 1], sampled bilinearly with wrap-around in
/// longitude.  Equirectangular: column 0 at longitude −180°, row 0 at latitude +90°.
class EarthTexture {
 public:
  /// Loads (once per process and path) an image file; throws InputError if it cannot be read.
  static std::shared_ptr<const EarthTexture> Load(const std::string& path);
  EarthTexture(int width, int height, std::vector<float> rgb);
  /// Reflectance at geodetic longitude/latitude [rad] (spherical Earth).
  void Sample(double lon_rad, double lat_rad, float out_rgb[3]) const;
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  std::vector<float> rgb_;
};

}  // namespace rcvs::render
