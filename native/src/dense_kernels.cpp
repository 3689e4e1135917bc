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

inline void store(double* p, vec v) { __builtin_memcpy(p, &v, sizeof v); }

// Keeps loaded vectors in registers: compilers otherwise fold each use into its FMA as a memory
// operand and load every column twice per tile (load-bound at the speed of one-column tiles).
inline void in_register(vec& a, vec& b, vec& c, vec& d) { asm("" : "+x"(a), "+x"(b), "+x"(c), "+x"(d)); }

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

// Blocks of four columns j of A, two columns i at a time: a 2 x 4 tile of dot products shares
// each load of X between four (or two) of them, vectorised along the rows of X. The tiles of a
// block start at its first column, so its 4 x 4 diagonal block is written whole (the entries
// above the diagonal too: cholesky updates them alongside, and nothing reads them).
void gram(const double* X, int ldx, int rows, int n, const double* w, double* A) {
  int j0 = 0;
  for (; j0 + 4 <= n; j0 += 4) {
    const double* c = X + j0 * ldx;
    double* Aj = A + j0 * n;
    int i = j0;
    for (; i + 2 <= n; i += 2) {
      const double* x0 = X + i * ldx;
      const double* x1 = x0 + ldx;
      vec a0 = {}, a1 = {}, a2 = {}, a3 = {}, b0 = {}, b1 = {}, b2 = {}, b3 = {};
      for (int k = 0; k < rows; k += W) {
        const vec u = load(x0 + k), v = load(x1 + k);
        vec c0 = load(c + k), c1 = load(c + ldx + k), c2 = load(c + 2 * ldx + k), c3 = load(c + 3 * ldx + k);
        in_register(c0, c1, c2, c3);
        a0 += c0 * u;
        a1 += c1 * u;
        a2 += c2 * u;
        a3 += c3 * u;
        b0 += c0 * v;
        b1 += c1 * v;
        b2 += c2 * v;
        b3 += c3 * v;
      }
      Aj[i] = sum(a0);
      Aj[n + i] = sum(a1);
      Aj[2 * n + i] = sum(a2);
      Aj[3 * n + i] = sum(a3);
      Aj[i + 1] = sum(b0);
      Aj[n + i + 1] = sum(b1);
      Aj[2 * n + i + 1] = sum(b2);
      Aj[3 * n + i + 1] = sum(b3);
    }
    if (i < n) {
      double out[4];
      dot4(X + i * ldx, c, ldx, rows, out);
      for (int m = 0; m < 4; ++m) Aj[m * n + i] = out[m];
    }
    for (int m = 0; m < 4; ++m) Aj[m * n + j0 + m] += w[j0 + m];
  }
  for (int j = j0; j < n; ++j) {  // the last n % 4 columns
    const double* xj = X + j * ldx;
    double* Aj = A + j * n;
    for (int i = j; i < n; ++i) Aj[i] = dot(xj, X + i * ldx, rows);
    Aj[j] += w[j];
  }
}

// Rows [i, i + R W) of the four columns a0..a3 (block columns j0..j0+3) updated by the finished
// columns p < j0: a_c(i) -= L(i, p) L(j0 + c, p), the rows in registers across the loop over p.
template <int R>
inline void block_update(double* A, int n, int j0, int i) {
  double* a = A + j0 * n + i;
  vec t[4][R];
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < R; ++r) t[c][r] = load(a + c * n + r * W);
  for (int p = 0; p < j0; ++p) {
    const double* l = A + p * n;
    vec x[R];
    for (int r = 0; r < R; ++r) x[r] = load(l + i + r * W);
    for (int c = 0; c < 4; ++c) {
      const double s = l[j0 + c];
      for (int r = 0; r < R; ++r) t[c][r] -= x[r] * s;
    }
  }
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < R; ++r) store(a + c * n + r * W, t[c][r]);
}

// The same for the last R < W rows, in scalars: 4 R independent sums across the loop over p.
template <int R>
inline void tail_update(double* A, int n, int j0, int i) {
  double* a = A + j0 * n + i;
  double t[4][R];
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < R; ++r) t[c][r] = a[c * n + r];
  for (int p = 0; p < j0; ++p) {
    const double* l = A + p * n;
    for (int c = 0; c < 4; ++c) {
      const double s = l[j0 + c];
      for (int r = 0; r < R; ++r) t[c][r] -= l[i + r] * s;
    }
  }
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < R; ++r) a[c * n + r] = t[c][r];
}

// Columns j0..j0+3, updated by every column before j0, factored among themselves: the 4 x 4
// diagonal block in scalars, then every row below it solved against that triangle, x_c =
// (a_c - Σ_{c' < c} x_c' L(j0 + c, j0 + c')) / L(j0 + c, j0 + c), W rows at a time (one pass over
// the block instead of one per column).
inline bool factor_block(double* A, int n, int j0, double* inv_diag) {
  double* a[4] = {A + j0 * n, A + (j0 + 1) * n, A + (j0 + 2) * n, A + (j0 + 3) * n};
  double L[4][4];  // L[c][c'] = L(j0 + c, j0 + c'), c' <= c
  double inv[4];
  for (int c = 0; c < 4; ++c) {
    for (int r = c; r < 4; ++r) {
      double t = a[c][j0 + r];
      for (int k = 0; k < c; ++k) t -= L[r][k] * L[c][k];
      if (r == c) {
        if (!(t > 0.0) || t == __builtin_inf()) return false;
        inv[c] = 1.0 / __builtin_sqrt(t);
        L[c][c] = t * inv[c];
      } else {
        L[r][c] = t * inv[c];
      }
      a[c][j0 + r] = L[r][c];
    }
    inv_diag[j0 + c] = inv[c];
  }
  int i = j0 + 4;
  for (; i + W <= n; i += W) {
    const vec x0 = load(a[0] + i) * inv[0];
    const vec x1 = (load(a[1] + i) - x0 * L[1][0]) * inv[1];
    const vec x2 = (load(a[2] + i) - x0 * L[2][0] - x1 * L[2][1]) * inv[2];
    const vec x3 = (load(a[3] + i) - x0 * L[3][0] - x1 * L[3][1] - x2 * L[3][2]) * inv[3];
    store(a[0] + i, x0);
    store(a[1] + i, x1);
    store(a[2] + i, x2);
    store(a[3] + i, x3);
  }
  for (; i < n; ++i) {
    const double x0 = a[0][i] * inv[0];
    const double x1 = (a[1][i] - x0 * L[1][0]) * inv[1];
    const double x2 = (a[2][i] - x0 * L[2][0] - x1 * L[2][1]) * inv[2];
    const double x3 = (a[3][i] - x0 * L[3][0] - x1 * L[3][1] - x2 * L[3][2]) * inv[3];
    a[0][i] = x0;
    a[1][i] = x1;
    a[2][i] = x2;
    a[3][i] = x3;
  }
  return true;
}

// Blocked left-looking Cholesky, four columns at a time. A block's four columns are first updated
// by every finished column p, with the rows in SIMD registers across the loop over p: each L(i, p)
// is loaded once for the four columns, and the block is loaded and stored once (a column-by-column
// update loads and stores it once per finished column). Then the block's columns are factored
// among themselves. The update starts at the block's first row, so it also touches the entries
// above the diagonal inside the block, which gram writes and nothing reads.
// inv_diag[j] = 1 / L(j, j), for the solves.
bool cholesky(double* A, int n, double* inv_diag) {
  // Column j, already updated by the columns before `first`: the rest, four at a time, then scaled.
  const auto factor_column = [&](int j, int first) {
    double* __restrict a = A + j * n + j;
    const int len = n - j;
    int p = first;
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
    return true;
  };
  int j0 = 0;
  for (; j0 + 4 <= n; j0 += 4) {
    if (j0 > 0) {
      int i = j0;
      for (; i + 2 * W <= n; i += 2 * W) block_update<2>(A, n, j0, i);
      for (; i + W <= n; i += W) block_update<1>(A, n, j0, i);
      switch (n - i) {  // the last rows, fewer than W
        case 1: tail_update<1>(A, n, j0, i); break;
        case 2: tail_update<2>(A, n, j0, i); break;
        case 3: tail_update<3>(A, n, j0, i); break;
        default: break;
      }
    }
    if (!factor_block(A, n, j0, inv_diag)) return false;
  }
  for (int j = j0; j < n; ++j)  // the last n % 4 columns, one by one
    if (!factor_column(j, 0)) return false;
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
