// The one place that talks to OpenBLAS's thread pool.  The BLAS is found at run time (dlsym), so
// a reference BLAS or another implementation works too: then this does nothing.
#pragma once

namespace rcvs {

/// openblas_set_num_threads(n) when OpenBLAS is the loaded BLAS and n > 0.  Why it matters: a
/// pool sized to the whole machine fights the project's own workers (LibTorch's, the SDP
/// solver's, an MPI rank beside this one).
void SetOpenBlasThreads(int n);

}  // namespace rcvs
