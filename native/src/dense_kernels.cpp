// The kernels of dense.hpp for one instruction set: compiled once per variant, DBFC_DENSE_NS
// naming it and DBFC_DENSE_WIDTH the doubles per SIMD register. No #include on purpose (dense.hpp).
#ifndef DBFC_DENSE_NS
#error "DBFC_DENSE_NS names the instruction-set variant"
#endif

namespace dbfc {
namespace dense {
namespace DBFC_DENSE_NS {
namespace {

constexpr int W = DBFC_DENSE_WIDTH;
typedef double vec __attribute__((vector_size(W * sizeof(double))));

inline vec load(const double* p) {
  vec v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}

inline double sum(vec v) {
  double s = 0.0;
  for (int l = 0; l < W; ++l) s += v[l];
  return s;
}

// y[0:len] += s x[0:len]; contiguous, so it vectorises without reassociating anything.
inline void axpy(double* __restrict y, const double* __restrict x, double s, int len) {
  for (int i = 0; i < len; ++i) y[i] += s * x[i];
}

// Dot products of column x with four columns (stride ldx), vectorised along the rows.
inline void dot4(const double* x, const double* c, int ldx, int rows, double* out) {
  vec a0 = {}, a1 = {}, a2 = {}, a3 = {};
  for (int k = 0; k < rows; k += W) {
    const vec b = load(x + k);
    a0 += load(c + k) * b;
    a1 += load(c + ldx + k) * b;
    a2 += load(c + 2 * ldx + k) * b;
    a3 += load(c + 3 * ldx + k) * b;
  }
  out[0] = sum(a0);
  out[1] = sum(a1);
  out[2] = sum(a2);
  out[3] = sum(a3);
}

// rows: a multiple of W.
inline double dot(const double* x, const double* c, int rows) {
  vec a = {};
  for (int k = 0; k < rows; k += W) a += load(c + k) * load(x + k);
  return sum(a);
}

}  // namespace

void gram(const double* X, int ldx, int rows, int n, double w, double* A) {
  for (int j = 0; j < n; ++j) {
    const double* xj = X + j * ldx;
    double* Aj = A + j * n;
    int i = j;
    for (; i + 4 <= n; i += 4) dot4(xj, X + i * ldx, ldx, rows, Aj + i);
    for (; i < n; ++i) Aj[i] = dot(xj, X + i * ldx, rows);
    Aj[j] += w;
  }
}

// Left-looking (column) Cholesky: column j is updated by the finished columns, four at a time,
// so it is loaded and stored once per four axpys. inv_diag[j] = 1 / L(j, j), for the solves.
bool cholesky(double* A, int n, double* inv_diag) {
  for (int j = 0; j < n; ++j) {
    double* __restrict a = A + j * n + j;
    const int len = n - j;
    int p = 0;
    for (; p + 4 <= j; p += 4) {
      const double* c0 = A + p * n + j;
      const double* c1 = c0 + n;
      const double* c2 = c1 + n;
      const double* c3 = c2 + n;
      const double s0 = c0[0], s1 = c1[0], s2 = c2[0], s3 = c3[0];  // L(j, p..p+3)
      for (int i = 0; i < len; ++i) a[i] -= (s0 * c0[i] + s1 * c1[i]) + (s2 * c2[i] + s3 * c3[i]);
    }
    for (; p < j; ++p) axpy(a, A + p * n + j, -A[p * n + j], len);
    const double d = a[0];
    if (!(d > 0.0) || d == __builtin_inf()) return false;
    const double s = 1.0 / __builtin_sqrt(d);
    for (int i = 0; i < len; ++i) a[i] *= s;
    inv_diag[j] = s;
  }
  return true;
}

// Both triangular solves in blocks of four columns: a block's 4 x 4 triangle is solved in scalars,
// then the rest of b is updated by its four columns in one pass (forward), or the block's four
// dot products with the solved tail share one pass over it (backward). Multiplications by
// 1 / L(j, j) instead of divisions keep the dependent chain from b[0] to b[n-1] short.
void cholesky_solve(const double* L, const double* inv_diag, int n, double* b) {
  int j = 0;
  for (; j + 4 <= n; j += 4) {  // L z = b
    const double* c0 = L + j * n;
    const double* c1 = c0 + n;
    const double* c2 = c1 + n;
    const double* c3 = c2 + n;
    const double b0 = b[j] * inv_diag[j];
    const double b1 = (b[j + 1] - c0[j + 1] * b0) * inv_diag[j + 1];
    const double b2 = (b[j + 2] - c0[j + 2] * b0 - c1[j + 2] * b1) * inv_diag[j + 2];
    const double b3 = (b[j + 3] - c0[j + 3] * b0 - c1[j + 3] * b1 - c2[j + 3] * b2) * inv_diag[j + 3];
    b[j] = b0;
    b[j + 1] = b1;
    b[j + 2] = b2;
    b[j + 3] = b3;
    for (int i = j + 4; i < n; ++i) b[i] -= (b0 * c0[i] + b1 * c1[i]) + (b2 * c2[i] + b3 * c3[i]);
  }
  for (; j < n; ++j) {
    const double bj = b[j] * inv_diag[j];
    b[j] = bj;
    axpy(b + j + 1, L + j * n + j + 1, -bj, n - j - 1);
  }
  // Lᵀ x = z: row j of Lᵀ is column j of L below the diagonal. The last n % 4 rows one by one,
  // then blocks of four upwards.
  int top = n / 4 * 4;
  for (int r = n - 1; r >= top; --r) {
    const double* Lr = L + r * n;
    double s = b[r];
    for (int i = r + 1; i < n; ++i) s -= Lr[i] * b[i];
    b[r] = s * inv_diag[r];
  }
  for (j = top - 4; j >= 0; j -= 4) {
    const double* c0 = L + j * n;
    const double* c1 = c0 + n;
    const double* c2 = c1 + n;
    const double* c3 = c2 + n;
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    for (int i = j + 4; i < n; ++i) {
      const double x = b[i];
      s0 += c0[i] * x;
      s1 += c1[i] * x;
      s2 += c2[i] * x;
      s3 += c3[i] * x;
    }
    const double x3 = (b[j + 3] - s3) * inv_diag[j + 3];
    const double x2 = (b[j + 2] - s2 - c2[j + 3] * x3) * inv_diag[j + 2];
    const double x1 = (b[j + 1] - s1 - c1[j + 2] * x2 - c1[j + 3] * x3) * inv_diag[j + 1];
    const double x0 = (b[j] - s0 - c0[j + 1] * x1 - c0[j + 2] * x2 - c0[j + 3] * x3) * inv_diag[j];
    b[j] = x0;
    b[j + 1] = x1;
    b[j + 2] = x2;
    b[j + 3] = x3;
  }
}

void gemv_transposed(const double* X, int ldx, int rows, int n, const double* y, double* out) {
  int j = 0;
  for (; j + 4 <= n; j += 4) dot4(y, X + j * ldx, ldx, rows, out + j);
  for (; j < n; ++j) out[j] = dot(y, X + j * ldx, rows);
}

void residual(const double* X, int ldx, int rows, int n, const double* q, const double* y, double* out) {
  for (int k = 0; k < rows; ++k) out[k] = y[k];
  for (int j = 0; j < n; ++j) axpy(out, X + j * ldx, -q[j], rows);
}

}  // namespace DBFC_DENSE_NS
}  // namespace dense
}  // namespace dbfc
