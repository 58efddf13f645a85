// The raw-byte records the ranks exchange (src/verify/internal/bytes.h): what is put is read
// back bit for bit in the same order, and a short record is an error naming it.
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/types.h"
#include "verify/internal/bytes.h"

namespace rcvs::verify::internal {
namespace {

uint64_t Bits(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

TEST(ByteRecord, ValuesStringsAndMatricesReadBackBitForBit) {
  // Values a decimal text form would lose or change: −0, a NaN payload, the smallest subnormal,
  // and a double that needs all 17 significant digits.
  const double nan_payload = std::bit_cast<double>(uint64_t{0x7ff8000000001234});
  const double values[] = {-0.0, nan_payload, std::numeric_limits<double>::denorm_min(), 0.1 + 0.2,
                           -std::numeric_limits<double>::infinity()};
  Vec6 x;
  x << 1.0 / 3.0, -2.5e-300, 7.0, 0.0, -0.0, 1e308;
  std::string s;
  for (double v : values) PutBytes(&s, v);
  PutString(&s, std::string("why\0not", 7));
  PutBytes(&s, 42);
  PutMatrix(&s, x);
  PutBytes(&s, true);
  ByteReader in(s, "test record");
  for (double v : values) EXPECT_EQ(Bits(in.Get<double>()), Bits(v));
  EXPECT_EQ(in.GetString(), std::string("why\0not", 7));
  EXPECT_EQ(in.Get<int>(), 42);
  Vec6 y;
  in.GetMatrix(&y);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(Bits(y(i)), Bits(x(i))) << i;
  EXPECT_TRUE(in.Get<bool>());
  EXPECT_TRUE(in.done());
}

TEST(ByteRecord, AShortRecordIsAnErrorNamingIt) {
  std::string s;
  PutBytes(&s, 1.5);
  s.pop_back();
  ByteReader in(s, "verify: rank 1's record");
  try {
    in.Get<double>();
    ADD_FAILURE() << "a truncated double was read";
  } catch (const RunError& e) {
    EXPECT_EQ(std::string(e.what()), "verify: rank 1's record is truncated");
  }
  // A string whose length runs past the end.
  std::string t;
  PutBytes(&t, size_t{100});
  t += "abc";
  ByteReader short_string(t, "r");
  EXPECT_THROW(short_string.GetString(), RunError);
}

}  // namespace
}  // namespace rcvs::verify::internal
