/* Numeric kernels of _cepoch.c (included there, one translation unit): the mixtures and
 * projections over the samples, the Kronecker-structured normal-matrix product, and the
 * triangular solves with a Cholesky factor. Rows are samples-last and contiguous; AVX2 + FMA.
 */
#ifndef TSLA_CEPOCH_KERNELS_H
#define TSLA_CEPOCH_KERNELS_H

#include <immintrin.h>
#include <string.h>

/* ------------------------------------------------------------------ mixtures */

#define CHUNK 128

/* out[s] = sum_j wbar_j[s] f_j[s] with f_j[s] = sum_l coef[j * ldc + l] Z[l][s], over the
   first `rows` samples (rows of wbar and Z of length ldw and ldz); also f_j into
   F + j * ldf when F is not NULL. In chunks of samples that stay in L1. */
static void mix(const double *wbar, int ldw, int R, const double *coef, int ldc, int q,
                const double *Z, int ldz, int rows, double *out, double *F, int ldf) {
    double f[CHUNK], acc[CHUNK];
    int s0 = 0;
    if (q <= 8) { /* four samples at a time: their q terms stay in registers for all rules */
        __m256d z[8];
        for (; s0 + 4 <= rows; s0 += 4) {
            for (int l = 0; l < q; l++) z[l] = _mm256_loadu_pd(Z + (size_t)l * ldz + s0);
            __m256d a = _mm256_setzero_pd();
            for (int j = 0; j < R; j++) {
                const double *c = coef + (size_t)j * ldc;
                __m256d fj = _mm256_mul_pd(_mm256_set1_pd(c[0]), z[0]);
                for (int l = 1; l < q; l++) fj = _mm256_fmadd_pd(_mm256_set1_pd(c[l]), z[l], fj);
                a = _mm256_fmadd_pd(_mm256_loadu_pd(wbar + (size_t)j * ldw + s0), fj, a);
                if (F != NULL) _mm256_storeu_pd(F + (size_t)j * ldf + s0, fj);
            }
            _mm256_storeu_pd(out + s0, a);
        }
    }
    for (; s0 < rows; s0 += CHUNK) {
        const int m = rows - s0 < CHUNK ? rows - s0 : CHUNK;
        for (int s = 0; s < m; s++) acc[s] = 0.0;
        for (int j = 0; j < R; j++) {
            const double *c = coef + (size_t)j * ldc;
            const double *z = Z + s0;
            for (int s = 0; s < m; s++) f[s] = c[0] * z[s];
            for (int l = 1; l < q; l++) {
                const double cl = c[l];
                const double *zl = Z + (size_t)l * ldz + s0;
                for (int s = 0; s < m; s++) f[s] += cl * zl[s];
            }
            const double *wb = wbar + (size_t)j * ldw + s0;
            for (int s = 0; s < m; s++) acc[s] += wb[s] * f[s];
            if (F != NULL) memcpy(F + (size_t)j * ldf + s0, f, sizeof(double) * m);
        }
        memcpy(out + s0, acc, sizeof(double) * m);
    }
}

/* out[j * q + l] = sum_s wbar_j[s] X_l[s] (the first nt samples) */
static void project(const double *wbar, int ldw, int R, const double *X, int q, int nt,
                    double *out) {
    for (int j = 0; j < R; j++) {
        const double *wb = wbar + (size_t)j * ldw;
        for (int l = 0; l < q; l++) {
            const double *x = X + (size_t)l * nt;
            __m256d a0 = _mm256_setzero_pd(), a1 = a0, a2 = a0, a3 = a0;
            int s = 0;
            for (; s + 16 <= nt; s += 16) { /* four chains: the adds' latency is hidden */
                a0 = _mm256_fmadd_pd(_mm256_loadu_pd(wb + s), _mm256_loadu_pd(x + s), a0);
                a1 = _mm256_fmadd_pd(_mm256_loadu_pd(wb + s + 4), _mm256_loadu_pd(x + s + 4), a1);
                a2 = _mm256_fmadd_pd(_mm256_loadu_pd(wb + s + 8), _mm256_loadu_pd(x + s + 8), a2);
                a3 = _mm256_fmadd_pd(_mm256_loadu_pd(wb + s + 12), _mm256_loadu_pd(x + s + 12), a3);
            }
            double t[4];
            _mm256_storeu_pd(t, _mm256_add_pd(_mm256_add_pd(a0, a1), _mm256_add_pd(a2, a3)));
            double acc = (t[0] + t[1]) + (t[2] + t[3]);
            for (; s < nt; s++) acc += wb[s] * x[s];
            out[j * q + l] = acc;
        }
    }
}

/* ------------------------------------------------------------------ normal matrix */

/* C[u0 + r][p0 + k] = sum_s wbar_a[s] wbar_b[s] Pu[p0 + k][s] for the pairs (a, b) of
   rows u0 (a0, b0) and u0 + 1 (a1, b1), k < PC: a 2 x PC block of accumulators in
   registers, the pair products formed on the fly (no (U, nt) array is written) */
static inline __attribute__((always_inline)) void pair_block(
        const double *a0, const double *b0, const double *a1, const double *b1,
        const double *Pt, int ldp, int nt, int PC, double *c0, double *c1) {
    __m256d x0[5], x1[5];
    for (int k = 0; k < PC; k++) x0[k] = x1[k] = _mm256_setzero_pd();
    int s = 0;
    for (; s + 4 <= nt; s += 4) {
        const __m256d w0 = _mm256_mul_pd(_mm256_loadu_pd(a0 + s), _mm256_loadu_pd(b0 + s));
        const __m256d w1 = _mm256_mul_pd(_mm256_loadu_pd(a1 + s), _mm256_loadu_pd(b1 + s));
        for (int k = 0; k < PC; k++) {
            const __m256d pk = _mm256_loadu_pd(Pt + (size_t)k * ldp + s);
            x0[k] = _mm256_fmadd_pd(w0, pk, x0[k]);
            x1[k] = _mm256_fmadd_pd(w1, pk, x1[k]);
        }
    }
    for (int k = 0; k < PC; k++) {
        double t0[4], t1[4];
        _mm256_storeu_pd(t0, x0[k]);
        _mm256_storeu_pd(t1, x1[k]);
        double r0 = (t0[0] + t0[1]) + (t0[2] + t0[3]), r1 = (t1[0] + t1[1]) + (t1[2] + t1[3]);
        for (int r = s; r < nt; r++) {
            r0 += a0[r] * b0[r] * Pt[(size_t)k * ldp + r];
            r1 += a1[r] * b1[r] * Pt[(size_t)k * ldp + r];
        }
        c0[k] += r0;
        c1[k] += r1;
    }
}

/* C (U, npu) = W2 Pu over the training rows, W2_u = wbar_jrep[u] wbar_krep[u]. (Summing in
   chunks of samples that stay in L1 was slower here, at every chunk size tried.) */
static void pair_products(const double *wbar, int ldw, int nt, int U, const int *jrep,
                          const int *krep, const double *PuT, int npu, double *C) {
    double spare[5];
    memset(C, 0, sizeof(double) * (size_t)U * npu);
    for (int u = 0; u < U; u += 2) {
        const double *a0 = wbar + (size_t)jrep[u] * ldw, *b0 = wbar + (size_t)krep[u] * ldw;
        const int pair = u + 1 < U;
        const double *a1 = pair ? wbar + (size_t)jrep[u + 1] * ldw : a0;
        const double *b1 = pair ? wbar + (size_t)krep[u + 1] * ldw : b0;
        for (int p0 = 0; p0 < npu; p0 += 5) {
            const double *Pt = PuT + (size_t)p0 * nt;
            double *c0 = C + (size_t)u * npu + p0;
            double *c1 = pair ? C + (size_t)(u + 1) * npu + p0 : spare;
            switch (npu - p0 < 5 ? npu - p0 : 5) {
            case 5: pair_block(a0, b0, a1, b1, Pt, nt, nt, 5, c0, c1); break;
            case 4: pair_block(a0, b0, a1, b1, Pt, nt, nt, 4, c0, c1); break;
            case 3: pair_block(a0, b0, a1, b1, Pt, nt, nt, 3, c0, c1); break;
            case 2: pair_block(a0, b0, a1, b1, Pt, nt, nt, 2, c0, c1); break;
            default: pair_block(a0, b0, a1, b1, Pt, nt, nt, 1, c0, c1); break;
            }
        }
    }
}

/* ------------------------------------------------------------------ triangular solves */

/* sum_k a[k] b[k], k < len: two chains of four lanes */
static inline double dot(const double *a, const double *b, int len) {
    __m256d x0 = _mm256_setzero_pd(), x1 = x0;
    int k = 0;
    for (; k + 8 <= len; k += 8) {
        x0 = _mm256_fmadd_pd(_mm256_loadu_pd(a + k), _mm256_loadu_pd(b + k), x0);
        x1 = _mm256_fmadd_pd(_mm256_loadu_pd(a + k + 4), _mm256_loadu_pd(b + k + 4), x1);
    }
    if (k + 4 <= len) {
        x0 = _mm256_fmadd_pd(_mm256_loadu_pd(a + k), _mm256_loadu_pd(b + k), x0);
        k += 4;
    }
    double t[4];
    _mm256_storeu_pd(t, _mm256_add_pd(x0, x1));
    double acc = (t[0] + t[1]) + (t[2] + t[3]);
    for (; k < len; k++) acc += a[k] * b[k];
    return acc;
}

/* b = (L L^T)^{-1} b, L lower and row-major (P, P): the factor LAPACK's dpotrf("U")
   leaves in a column-major matrix is U = L^T, the same memory */
static void cholesky_solve(const double *L, int P, double *b) {
    for (int j = 0; j < P; j++) { /* L z = b */
        const double *Lj = L + (size_t)j * P;
        b[j] = (b[j] - dot(Lj, b, j)) / Lj[j];
    }
    for (int j = P - 1; j >= 0; j--) { /* L^T x = z, by columns of L^T = rows of L */
        const double *Lj = L + (size_t)j * P;
        const double x = b[j] / Lj[j];
        b[j] = x;
        for (int k = 0; k < j; k++) b[k] -= x * Lj[k];
    }
}

#endif
