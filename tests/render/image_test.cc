// The image codec: which library implements it, and a PNG round trip.
#include "render/image.h"

#include <dlfcn.h>

#include <string>

#include <gtest/gtest.h>
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

namespace rcvs::render {
namespace {

std::string LibraryOf(const void* function) {
  Dl_info info{};
  if (dladdr(function, &info) == 0 || info.dli_fname == nullptr) return "";
  return info.dli_fname;
}

// libdraco (through assimp) exports a second copy of stb; the codec must be Debian's libstb, the
// library the build declares, not whichever copy the linker happened to keep.
TEST(ImageCodec, IsDebiansLibstbNotAnotherLibrarysCopy) {
  for (const void* f : {reinterpret_cast<const void*>(&stbi_write_png_to_func),
                        reinterpret_cast<const void*>(&stbi_load_from_memory)}) {
    const std::string lib = LibraryOf(f);
    EXPECT_NE(lib.find("libstb.so"), std::string::npos) << lib;
  }
}

TEST(ImageCodec, PngRoundTripIsExact) {
  Image img;
  img.width = 5;
  img.height = 3;
  for (int i = 0; i < 3 * 5 * 3; ++i) img.data.push_back(static_cast<unsigned char>((37 * i + 11) % 256));
  const Image back = DecodeImage(EncodePng(img), "round trip");
  EXPECT_EQ(back.width, 5);
  EXPECT_EQ(back.height, 3);
  EXPECT_EQ(back.data, img.data);
}

}  // namespace
}  // namespace rcvs::render
