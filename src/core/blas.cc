#include "core/blas.h"

#include <dlfcn.h>

namespace rcvs {

void SetOpenBlasThreads(int n) {
  if (n <= 0) return;
  using SetThreads = void (*)(int);
  static const auto fn = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  if (fn != nullptr) fn(n);
}

}  // namespace rcvs
