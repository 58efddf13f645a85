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

/// Linear-ish RGB reflectance texture in [0, 1], sampled bilinearly.  The Earth's is
/// equirectangular (column 0 at longitude −180°, row 0 at latitude +90°, wrap-around in
/// longitude); a mesh's diffuse texture is sampled at texture coordinates (SampleUv).
class EarthTexture {
 public:
  /// Loads (once per process and path) an image file; throws InputError if it cannot be read.
  static std::shared_ptr<const EarthTexture> Load(const std::string& path);
  /// The texture of a decoded 8-bit image (value = DN / 255).
  static std::shared_ptr<const EarthTexture> FromImage(const Image& image);
  EarthTexture(int width, int height, std::vector<float> rgb);
  /// Reflectance at geodetic longitude/latitude [rad] (spherical Earth).
  void Sample(double lon_rad, double lat_rad, float out_rgb[3]) const;
  /// Value at texture coordinates (s, t) of a mesh (OpenGL convention: t = 0 is the bottom row),
  /// repeating in both directions.
  void SampleUv(double s, double t, float out_rgb[3]) const;
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  /// Bilinear between texel centres at continuous texel position (x, y); x wraps, y wraps
  /// if wrap_y (else the caller has clamped it).
  void Bilinear(double x, double y, bool wrap_y, float out_rgb[3]) const;

  int width_, height_;
  std::vector<float> rgb_;
};

}  // namespace rcvs::render
