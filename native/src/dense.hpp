// Dense kernels for eq (20): the normal matrix XᵀX, its Cholesky factor and the triangular solves,
// at the sizes of a humanoid (n = nv ≈ 30, X with ≈ 40 rows).
//
// Why not Eigen here: the extension is built without -march=native (see CMakeLists.txt), so
// Eigen's kernels are SSE2 and, at these sizes, dominated by their blocking overhead. These are
// plain loops over contiguous columns, compiled twice, for the baseline instruction set and for
// AVX2 + FMA, and picked once at load time by what the CPU supports. The translation unit that
// holds them includes no header (no Eigen, no std), so the two builds share no inline code and the
// AVX2 build cannot leak into anything else.
//
// Storage: column-major; X is rows x n with leading dimension ldx, and `rows` a multiple of
// kRowBlock whose rows past the problem's are zero (they add exact zeros).
#pragma once

namespace dbfc {
namespace dense {

constexpr int kRowBlock = 4;

// Round a row count up to a multiple of kRowBlock.
constexpr int padded_rows(int rows) { return (rows + kRowBlock - 1) / kRowBlock * kRowBlock; }

struct Kernels {
  // Lower triangle of A = XᵀX + diag(w) (A: n x n, leading dimension n; w: n).
  void (*gram)(const double* X, int ldx, int rows, int n, const double* w, double* A);
  // In-place lower Cholesky factor of A (n x n, lower triangle read and written) and the inverse
  // of its diagonal (inv_diag, n); false if A is not numerically positive definite.
  bool (*cholesky)(double* A, int n, double* inv_diag);
  // b <- (L Lᵀ)⁻¹ b for the factor L and inverse diagonal of `cholesky`.
  void (*cholesky_solve)(const double* L, const double* inv_diag, int n, double* b);
  // out (n) = Xᵀ y, y with `rows` entries.
  void (*gemv_transposed)(const double* X, int ldx, int rows, int n, const double* y, double* out);
  // out (rows) = y - X q.
  void (*residual)(const double* X, int ldx, int rows, int n, const double* q, const double* y, double* out);
  const char* name;
};

// q = argmin ||X q - y||² + ||q - q_ref||²_W = (XᵀX + W)⁻¹ (Xᵀ y + W q_ref), W = diag(w) (w: n
// entries; q_ref: n, or null for zero) through the Cholesky factor of the normal matrix, then one
// step of iterative refinement on the unformed problem, q += (XᵀX + W)⁻¹ (Xᵀ(y - X q) - W (q -
// q_ref)). The normal matrix of eq (20) has cond ~1e10 (its weights are tiny), so the factor alone
// leaves relative errors ~1e-7 in q (and any two implementations differ by as much); the refinement
// brings q to ~1e-12 of the exact solution for two mat-vecs and two triangular solves. Workspace: A
// (n x n, left holding the factor), r (rows), s and d (n each). False when XᵀX + W is not
// numerically positive definite (non-finite X).
bool regularized_least_squares(const Kernels& k, const double* X, int ldx, int rows, int n, const double* y,
                               const double* w, const double* q_ref, double* q, double* A, double* r, double* s,
                               double* d);

// The variant this CPU runs: "avx2" (AVX2 and FMA) or "generic". DBFC_NATIVE_KERNELS=generic in the
// environment forces the baseline (to test both on one machine).
const Kernels& kernels();

// A variant by name ("generic", or "avx2" where built and supported); throws std::invalid_argument.
const Kernels& kernels(const char* name);

}  // namespace dense
}  // namespace dbfc
