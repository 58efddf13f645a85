// The one place that talks to OpenBLAS's thread pool.  The BLAS is found at run time (dlsym), so
// a reference BLAS or another implementation works too: then this does nothing.
#pragma once

namespace rcvs {

/// The address of `symbol` in the loaded libraries, or in `library` (a soname such as
/// "libdnnl.so.2") if that is loaded but outside the default scope; nullptr if neither has it.
void* FindLoadedSymbol(const char* library, const char* symbol);

/// openblas_set_num_threads(n) when OpenBLAS is the loaded BLAS and n > 0.  Why it matters: a
/// pool sized to the whole machine fights the project's own workers (LibTorch's, the SDP
/// solver's, an MPI rank beside this one).
void SetOpenBlasThreads(int n);

/// Switches a DYNAMIC_ARCH OpenBLAS to the kernels of `core` (an OPENBLAS_CORETYPE name such as
/// "Haswell"), which it otherwise picks from the CPU when it is loaded.  Call it before any BLAS
/// call runs on another thread.  Returns the core in effect afterwards ("" when the loaded BLAS
/// is no DYNAMIC_ARCH OpenBLAS: then nothing changes).
const char* SelectOpenBlasCore(const char* core);

}  // namespace rcvs
