// Variant selection for dense.hpp.
#include "dense.hpp"

#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

namespace dbfc {
namespace dense {

#define DBFC_DENSE_DECLARE(NS)                                                                        \
  namespace NS {                                                                                      \
  void gram(const double*, int, int, int, const double*, double*);                                    \
  bool cholesky(double*, int, double*);                                                               \
  void cholesky_solve(const double*, const double*, int, double*);                                    \
  void gemv_transposed(const double*, int, int, int, const double*, double*);                         \
  void residual(const double*, int, int, int, const double*, const double*, double*);                 \
  }                                                                                                   \
  static const Kernels k_##NS = {NS::gram, NS::cholesky, NS::cholesky_solve, NS::gemv_transposed, \
                                 NS::residual, #NS};

DBFC_DENSE_DECLARE(generic)
#ifdef DBFC_HAVE_AVX2_KERNELS
DBFC_DENSE_DECLARE(avx2)
#endif
#undef DBFC_DENSE_DECLARE

namespace {

bool avx2_supported() {
#ifdef DBFC_HAVE_AVX2_KERNELS
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}

const Kernels& select() {
  const char* forced = std::getenv("DBFC_NATIVE_KERNELS");
  if (forced != nullptr && *forced != '\0') return kernels(forced);
  return avx2_supported() ? kernels("avx2") : k_generic;
}

}  // namespace

const Kernels& kernels(const char* name) {
  if (std::strcmp(name, "generic") == 0) return k_generic;
#ifdef DBFC_HAVE_AVX2_KERNELS
  if (std::strcmp(name, "avx2") == 0) {
    if (!avx2_supported()) throw std::invalid_argument("this CPU lacks AVX2/FMA: the avx2 kernels cannot run");
    return k_avx2;
  }
#endif
  throw std::invalid_argument(std::string("unknown dense kernels '") + name + "' (this build and CPU run: generic" +
                              (avx2_supported() ? ", avx2)" : ")"));
}

bool regularized_least_squares(const Kernels& k, const double* X, int ldx, int rows, int n, const double* y,
                               const double* w, const double* q_ref, double* q, double* A, double* r, double* s,
                               double* d) {
  k.gram(X, ldx, rows, n, w, A);
  k.gemv_transposed(X, ldx, rows, n, y, q);
  if (q_ref != nullptr)
    for (int i = 0; i < n; ++i) q[i] += w[i] * q_ref[i];
  if (!k.cholesky(A, n, d)) return false;
  k.cholesky_solve(A, d, n, q);
  k.residual(X, ldx, rows, n, q, y, r);
  k.gemv_transposed(X, ldx, rows, n, r, s);
  for (int i = 0; i < n; ++i) s[i] -= w[i] * (q_ref != nullptr ? q[i] - q_ref[i] : q[i]);
  k.cholesky_solve(A, d, n, s);
  for (int i = 0; i < n; ++i) q[i] += s[i];
  return true;
}

const Kernels& kernels() {
  static const Kernels& chosen = select();
  return chosen;
}

}  // namespace dense
}  // namespace dbfc
