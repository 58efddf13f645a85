// core/blas.h: the OpenBLAS pool is set where OpenBLAS is the loaded BLAS.
#include <dlfcn.h>

#include <gtest/gtest.h>

#include "core/blas.h"

namespace rcvs {
namespace {

TEST(OpenBlas, TheThreadCountIsSetWhenOpenBlasIsLoaded) {
  using Get = int (*)();
  const auto get = reinterpret_cast<Get>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  if (get == nullptr) GTEST_SKIP() << "OpenBLAS is not the loaded BLAS";
  SetOpenBlasThreads(2);
  EXPECT_EQ(get(), 2);
  SetOpenBlasThreads(1);
  EXPECT_EQ(get(), 1);
  SetOpenBlasThreads(0);  // n <= 0 leaves it as it is
  EXPECT_EQ(get(), 1);
}

}  // namespace
}  // namespace rcvs
