#include "core/blas.h"

#include <dlfcn.h>

#include <cstdlib>
#include <string>

namespace rcvs {

void* FindLoadedSymbol(const char* library, const char* symbol) {
  if (void* p = dlsym(RTLD_DEFAULT, symbol)) return p;
  // A library loaded with RTLD_LOCAL (as the Python module's dependencies are) is not in the
  // default scope; ask it by name, without loading it.
  void* handle = dlopen(library, RTLD_LAZY | RTLD_NOLOAD);
  if (handle == nullptr) return nullptr;
  void* p = dlsym(handle, symbol);
  dlclose(handle);  // drops the reference RTLD_NOLOAD took; the library stays loaded
  return p;
}

namespace {
void* FindOpenBlas(const char* symbol) { return FindLoadedSymbol("libopenblas.so.0", symbol); }
}  // namespace

void SetOpenBlasThreads(int n) {
  if (n <= 0) return;
  using SetThreads = void (*)(int);
  static const auto fn = reinterpret_cast<SetThreads>(FindOpenBlas("openblas_set_num_threads"));
  if (fn != nullptr) fn(n);
}

const char* SelectOpenBlasCore(const char* core) {
  // OpenBLAS reads OPENBLAS_CORETYPE in gotoblas_dynamic_init, which its constructor runs once at
  // load and which returns at once while a core is set; gotoblas_dynamic_quit unsets it.  Both
  // are exported by every DYNAMIC_ARCH build (0.3.x).
  using Void = void (*)();
  using Name = char* (*)();
  const auto quit = reinterpret_cast<Void>(FindOpenBlas("gotoblas_dynamic_quit"));
  const auto init = reinterpret_cast<Void>(FindOpenBlas("gotoblas_dynamic_init"));
  const auto name = reinterpret_cast<Name>(FindOpenBlas("openblas_get_corename"));
  if (quit == nullptr || init == nullptr || name == nullptr) return "";
  const char* old = std::getenv("OPENBLAS_CORETYPE");
  const std::string saved = old != nullptr ? old : "";
  setenv("OPENBLAS_CORETYPE", core, 1);
  quit();
  init();
  if (old != nullptr) {
    setenv("OPENBLAS_CORETYPE", saved.c_str(), 1);
  } else {
    unsetenv("OPENBLAS_CORETYPE");
  }
  return name();
}

}  // namespace rcvs
