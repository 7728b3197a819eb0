/* Compiled ANFIS hybrid training loop: the equations of training.py / kernel.py / lsq.py in C.
 *
 * One call runs the whole loop of tsla_controllers.anfis.training._epochs for the scope
 * of tsla_controllers.anfis.compiled (hybrid learning, gbellmf / gaussmf premises, no rule
 * weights). Per epoch:
 * - the forward pass over the training and checking rows: the MF arguments, gbellmf
 *   mu = 1 / (1 + exp(b ln t^2)) with glibc's libmvec for ln and exp, the firing strengths
 *   over the rules' shared prefixes, the normalisation;
 * - the consequents' normal equations A^T A theta = A^T y, A^T A from the Kronecker
 *   structure (the distinct rule-pair products against the distinct input-pair products,
 *   _cepoch_kernels.h), factored by LAPACK dpotrf (scipy's, a function pointer from
 *   scipy.linalg.cython_lapack, so its threads follow threadpoolctl), solved and refined
 *   with the true residual (seminormal iterative refinement, lsq.py's tests and limits);
 * - both RMSEs and the best models, the premise gradient (log-derivative form), the
 *   normalised step and MATLAB's step-size rule.
 *
 * Whatever the reference handles by a special path returns TSLA_FALLBACK with the epoch
 * (a row where no rule fires, a least-squares problem the refined Cholesky does not
 * solve to ACCEPT): the caller then runs the numpy loop, which has those paths.
 *
 * Layout: every per-sample array is row-major with samples last (contiguous rows).
 * Built by `make setup` (gcc -O3 -march=native, reassociated sums); loaded by compiled.py
 * with ctypes. Phase timers for benchmarks/anfis_profile.py with -DTSLA_PROFILE.
 */
#include <immintrin.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define TSLA_OK 0
#define TSLA_FALLBACK 1
#define TSLA_STOPPED 2
#define TSLA_NOMEM 3

/* Phase timers, compiled in with -DTSLA_PROFILE only (benchmarks/anfis_profile.py):
   seconds per phase summed over calls, read by tsla_anfis_profile() */
#define PH_MEMBERSHIP 0
#define PH_FIRING 1
#define PH_PAIRS 2
#define PH_CHOLESKY 3
#define PH_SOLVES 4
#define PH_OUTPUT 5
#define PH_GRADIENT 6
#define PH_STEP 7
#define N_PHASES 8
#ifdef TSLA_PROFILE
#include <time.h>
static double phase_s[N_PHASES];
static double phase_t0;
static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
#define PHASE_START() (phase_t0 = now_s())
#define PHASE_END(k) do { double t1_ = now_s(); phase_s[k] += t1_ - phase_t0; phase_t0 = t1_; } while (0)
#else
#define PHASE_START() ((void)0)
#define PHASE_END(k) ((void)0)
#endif

/* copies the phase totals (seconds) into out[N_PHASES] and resets them; returns the number
   of phases, 0 when built without TSLA_PROFILE */
int tsla_anfis_profile(double *out) {
#ifdef TSLA_PROFILE
    for (int k = 0; k < N_PHASES; k++) { out[k] = phase_s[k]; phase_s[k] = 0.0; }
    return N_PHASES;
#else
    (void)out;
    return 0;
#endif
}

#define KIND_GBELL 0
#define KIND_GAUSS 1

typedef void (*dpotrf_t)(const char *, const int *, double *, const int *, int *);
typedef int (*epoch_cb_t)(int, double, double, double);

/* glibc libmvec, AVX2 variants (4 doubles) */
__m256d _ZGVdN4v_log(__m256d);
__m256d _ZGVdN4v_exp(__m256d);

typedef struct {
    /* sizes */
    int n;        /* inputs */
    int R;        /* rules */
    int M;        /* MF rows */
    int nt;       /* training rows */
    int N;        /* all rows (training first, then checking) */
    int q;        /* consequent terms per rule: n + 1 (order 1) or 1 (order 0) */
    int U;        /* distinct rule-pair products */
    int npu;      /* distinct input-pair products q (q + 1) / 2 */
    int epochs;
    int shared;   /* one "last change" epoch for both directions of the step-size rule */
    int has_check;
    /* fixed data */
    const double *Zc;     /* (n + 1, N): [x - xc; 1] */
    const double *XaT;    /* (q, nt): training [x - xc, 1] (order 0: [1]), per term */
    const double *XaYT;   /* (q, nt): XaT * y */
    const double *PuT;    /* (npu, nt): distinct input-pair products xa_l xa_m (l <= m) */
    const double *y;      /* (N,) targets, training then checking */
    const double *xc;     /* (n,) the centring of the inputs (the training mean) */
    const int *kind;      /* (M,) */
    const int *gather;    /* (n, R): 1-based MF row of input i in rule j, 0: don't care */
    const int *jrep;      /* (U,) */
    const int *krep;      /* (U,) */
    const int *index;     /* (P * P,), P = R q: normal matrix entry -> C entry */
    /* options */
    double step_size, decrease_rate, increase_rate, error_goal;
    double accept, pivot_min;
    int max_refinements;
    /* libraries */
    dpotrf_t dpotrf;
    epoch_cb_t callback;  /* may be NULL; nonzero return stops training */
} problem_t;

typedef struct {
    double *params;       /* in: (M, 3) initial [a, b, c] / [sigma, c, 0]; out: last */
    double *cons;         /* in: (R, n + 1) initial centred consequents; out: last */
    double *train_rmse;   /* (epochs,) */
    double *check_rmse;   /* (epochs,) */
    double *steps;        /* (epochs,) */
    double *best_train_params, *best_train_cons;  /* (M, 3), (R, n + 1) */
    double *best_check_params, *best_check_cons;
    int epochs_run;
    int stop_reason;      /* 0 epochs, 1 error goal */
    int best_train_epoch, best_check_epoch;  /* 1-based, 0 none */
    int fallback_epoch;   /* with TSLA_FALLBACK */
    int refinements;
} result_t;

typedef struct {
    double *mu, *t, *L, *u, *v, *w, *wbar, *invs, *C, *A, *d, *phi, *dphi;
    double *scratch, *yhat, *e, *H, *D, *grad, *r, *xr, *pre;
    int *from; /* (R,): the first input where rule j's MF rows differ from rule j - 1's */
} work_t;

static double *take(double **cursor, size_t count) {
    double *p = *cursor;
    *cursor += (count + 3) & ~(size_t)3; /* 32-byte aligned slices */
    return p;
}

/* ------------------------------------------------------------------ forward pass */

/* ln(z) and exp(b z) over a row, four at a time (libmvec), the tail scalar */
static void log_row(const double *x, double *out, int N) {
    int s = 0;
    for (; s + 4 <= N; s += 4)
        _mm256_storeu_pd(out + s, _ZGVdN4v_log(_mm256_loadu_pd(x + s)));
    for (; s < N; s++) out[s] = log(x[s]);
}

static void exp_row(const double *x, double *out, int N) {
    int s = 0;
    for (; s + 4 <= N; s += 4)
        _mm256_storeu_pd(out + s, _ZGVdN4v_exp(_mm256_loadu_pd(x + s)));
    for (; s < N; s++) out[s] = exp(x[s]);
}

/* memberships, firing strengths, normalisation; returns 0, or 1 if some row fires no rule */
static int forward(const problem_t *p, const double *P, work_t *W, int grad) {
    const int N = p->N, nt = p->nt, M = p->M, R = p->R, n = p->n;
    double *mu = W->mu;
    for (int s = 0; s < N; s++) mu[s] = 1.0;
    for (int c = 0; c < M; c++) {
        const double *prm = P + 3 * c;
        double *t = W->t + (size_t)c * N, *L = W->L + (size_t)c * N, *u = W->u + (size_t)c * N;
        double *m = mu + (size_t)(c + 1) * N;
        /* the argument (x - c) / w = (x - xc) / w + (xc - c) / w (the inputs centred) */
        const double *x = W->xr + (size_t)c * N;
        const double inv_w = 1.0 / prm[0];
        const double shift = (W->r[c] - (p->kind[c] == KIND_GBELL ? prm[2] : prm[1])) * inv_w;
        for (int s = 0; s < N; s++) t[s] = x[s] * inv_w + shift;
        if (p->kind[c] == KIND_GBELL) {
            const double b = prm[1];
            for (int s = 0; s < N; s++) L[s] = t[s] * t[s];
            log_row(L, L, N); /* ln t^2, -inf where t = 0 */
            if (b == 0.0) {
                for (int s = 0; s < N; s++) u[s] = 1.0; /* (t^2)^0 = 1 */
            } else {
                for (int s = 0; s < N; s++) u[s] = b * L[s];
                exp_row(u, u, N); /* u = (t^2)^b */
            }
            for (int s = 0; s < N; s++) m[s] = 1.0 / (u[s] + 1.0);
            if (grad) {
                double *v = W->v + (size_t)c * nt;
                for (int s = 0; s < nt; s++) {
                    double vs = u[s] * m[s];
                    v[s] = isnan(vs) ? 1.0 : vs; /* u = inf: u / (1 + u) = 1 */
                }
            }
        } else {
            for (int s = 0; s < N; s++) L[s] = t[s] * t[s];
            for (int s = 0; s < N; s++) m[s] = -0.5 * L[s];
            exp_row(m, m, N);
        }
    }
    PHASE_END(PH_MEMBERSHIP);
    /* w_j = prod_i mu[gather[i, j]], left to right as the kernel's product tree, whose
       prefixes are shared too: pre[i] holds the product of the first i + 1 factors of the
       last rule, and a rule recomputes only from the first input where it differs from
       the rule before it (W->from[j]; a grid partition of m^n rules costs m + m^2 + ... +
       m^n row products). (Four samples at a time through all rules, in registers, was
       slower.) */
    double *S = W->invs;
    for (int j = 0; j < R; j++) {
        for (int i = W->from[j]; i < n; i++) {
            const double *b = mu + (size_t)p->gather[i * R + j] * N;
            double *dst = i == n - 1 ? W->w + (size_t)j * N : W->pre + (size_t)i * N;
            if (i == 0) {
                memcpy(dst, b, sizeof(double) * N);
            } else {
                const double *a = W->pre + (size_t)(i - 1) * N;
                for (int s = 0; s < N; s++) dst[s] = a[s] * b[s];
            }
        }
        const double *w = W->w + (size_t)j * N;
        if (j == 0) memcpy(S, w, sizeof(double) * N);
        else for (int s = 0; s < N; s++) S[s] += w[s];
    }
    for (int s = 0; s < N; s++) {
        if (!(S[s] != 0.0)) return 1;
        S[s] = 1.0 / S[s];
    }
    for (int j = 0; j < R; j++) {
        const double *w = W->w + (size_t)j * N;
        double *wb = W->wbar + (size_t)j * N;
        for (int s = 0; s < N; s++) wb[s] = w[s] * S[s];
    }
    PHASE_END(PH_FIRING);
    return 0;
}

#include "_cepoch_kernels.h"

/* ------------------------------------------------------------------ consequents */

/* centred consequents (R, n + 1) into cons; returns 0, or 1 for the reference's lstsq */
static int consequents(const problem_t *p, work_t *W, double *cons, int *refinements) {
    const int nt = p->nt, N = p->N, R = p->R, q = p->q, n = p->n;
    const int P = R * q;
    pair_products(W->wbar, N, nt, p->U, p->jrep, p->krep, p->PuT, p->npu, W->C);
    PHASE_END(PH_PAIRS);
    double *A = W->A, *d = W->d;
    for (int r = 0; r < P; r++) /* the lower triangle of A^T A */
        for (int c = 0; c <= r; c++) A[(size_t)r * P + c] = W->C[p->index[(size_t)r * P + c]];
    double dmin = INFINITY, dmax = -INFINITY;
    for (int k = 0; k < P; k++) {
        d[k] = A[(size_t)k * (P + 1)];
        if (d[k] < dmin) dmin = d[k];
        if (d[k] > dmax) dmax = d[k];
    }
    if (!(dmin > 0.0 && isfinite(dmax))) return 1;
    /* LAPACK reads and writes the lower triangle, in row-major terms. (A hand-written
       row-oriented factorisation, four columns at a time, was slower here: the terms inside
       each block form a chain of dependent multiply-adds.) */
    int info = 0;
    p->dpotrf("U", &P, A, &P, &info);
    if (info != 0) return 1;
    double pmin = INFINITY;
    for (int k = 0; k < P; k++) {
        double r = A[(size_t)k * (P + 1)];
        double s = r * r / d[k];
        if (s < pmin) pmin = s;
    }
    if (!(pmin >= p->pivot_min)) return 1;
    PHASE_END(PH_CHOLESKY);
    /* rhs = A^T y: wbar (R, nt) against XaY (q, nt) */
    double *phi = W->phi, *dphi = W->dphi;
    project(W->wbar, N, R, p->XaYT, q, nt, phi);
    cholesky_solve(A, P, phi);
    double *res = W->e, *xres = W->scratch; /* the residual, XaT * residual (q, nt) */
    for (int it = 0; it < p->max_refinements; it++) {
        /* r = y - A theta, A theta = sum_j wbar_j (sum_l theta_jl xa_l) */
        mix(W->wbar, N, R, phi, q, q, p->XaT, nt, nt, res, NULL, 0);
        for (int s = 0; s < nt; s++) res[s] = p->y[s] - res[s];
        /* g = A^T r */
        for (int l = 0; l < q; l++)
            for (int s = 0; s < nt; s++) xres[(size_t)l * nt + s] = p->XaT[(size_t)l * nt + s] * res[s];
        project(W->wbar, N, R, xres, q, nt, dphi);
        cholesky_solve(A, P, dphi);
        double dz2 = 0.0, z2 = 0.0;
        for (int k = 0; k < P; k++) {
            phi[k] += dphi[k];
            dz2 += dphi[k] * d[k] * dphi[k];
            z2 += phi[k] * d[k] * phi[k];
        }
        (*refinements)++;
        if (!isfinite(z2)) return 1;
        if (dz2 <= p->accept * p->accept * z2) {
            PHASE_END(PH_SOLVES);
            for (int j = 0; j < R; j++) {
                if (q == 1) {
                    for (int l = 0; l < n; l++) cons[j * (n + 1) + l] = 0.0;
                    cons[j * (n + 1) + n] = phi[j];
                } else {
                    for (int l = 0; l <= n; l++) cons[j * (n + 1) + l] = phi[j * q + l];
                }
            }
            return 0;
        }
    }
    return 1;
}

/* ------------------------------------------------------------------ gradient */

/* dE/dtheta (M, 3) over the training rows; returns its squared 2-norm */
static double premise_gradient(const problem_t *p, const double *P,
                               work_t *W) {
    const int nt = p->nt, N = p->N, R = p->R, M = p->M, n = p->n;
    double *H = W->H, *D = W->D;
    /* H_j = (f_j - yhat) wbar_j dE/dyhat, dE/dyhat = -2 e; H holds f_j (from the
       output's mixture) on entry */
    for (int j = 0; j < R; j++) {
        double *h = H + (size_t)j * nt;
        const double *wb = W->wbar + (size_t)j * N;
        for (int s = 0; s < nt; s++) h[s] = (h[s] - W->yhat[s]) * wb[s] * (W->e[s] * -2.0);
    }
    /* D_c = sum of H_j over the rules that use MF row c */
    memset(D, 0, sizeof(double) * (size_t)M * nt);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < R; j++) {
            const int c = p->gather[i * R + j];
            if (c == 0) continue;
            double *dc = D + (size_t)(c - 1) * nt;
            const double *h = H + (size_t)j * nt;
            for (int s = 0; s < nt; s++) dc[s] += h[s];
        }
    double sq = 0.0;
    for (int c = 0; c < M; c++) {
        const double *prm = P + 3 * c, *Dc = D + (size_t)c * nt;
        const double *t = W->t + (size_t)c * N, *L = W->L + (size_t)c * N;
        double *gr = W->grad + 3 * c;
        if (p->kind[c] == KIND_GBELL) {
            /* dln mu/da = 2 b v / a, dln mu/db = -v ln t^2, dln mu/dc = 2 b v / (a t) */
            const double *v = W->v + (size_t)c * nt;
            const double two_b_a = 2.0 * prm[1] / prm[0];
            double ga = 0.0, gb = 0.0, gc = 0.0;
            for (int s = 0; s < nt; s++) {
                const double Q = Dc[s] * v[s];
                ga += Q;
                if (t[s] != 0.0) {
                    gb -= Q * L[s];
                    gc += Q * (two_b_a / t[s]);
                }
            }
            gr[0] = two_b_a * ga;
            gr[1] = gb;
            gr[2] = gc;
        } else {
            /* dln mu/dsigma = d^2 / sigma, dln mu/dc = d / sigma */
            const double inv_s = 1.0 / prm[0];
            double gs = 0.0, gc = 0.0;
            for (int s = 0; s < nt; s++) {
                gs += Dc[s] * (L[s] * inv_s);
                gc += Dc[s] * (t[s] * inv_s);
            }
            gr[0] = gs;
            gr[1] = gc;
            gr[2] = 0.0;
        }
        sq += gr[0] * gr[0] + gr[1] * gr[1] + gr[2] * gr[2];
    }
    return sq;
}

/* ------------------------------------------------------------------ step-size rule */

static double update_step(const double *e, int i, double step, int *last_dec, int *last_inc,
                          const problem_t *p) {
    if (i >= 4 && i - *last_dec >= 4 && p->decrease_rate != 1.0 &&
        e[i] < e[i - 1] && e[i - 1] > e[i - 2] && e[i - 2] < e[i - 3] && e[i - 3] > e[i - 4]) {
        *last_dec = i;
        if (p->shared) *last_inc = i;
        return step * p->decrease_rate;
    }
    if (i >= 4 && i - *last_inc >= 4 && p->increase_rate != 1.0 &&
        e[i] < e[i - 1] && e[i - 1] < e[i - 2] && e[i - 2] < e[i - 3] && e[i - 3] < e[i - 4]) {
        if (p->shared) *last_dec = i;
        *last_inc = i;
        return step * p->increase_rate;
    }
    return step;
}

/* ------------------------------------------------------------------ the loop */

int tsla_anfis_train(const problem_t *problem, result_t *out) {
    const problem_t *p = problem;
    const int N = p->N, nt = p->nt, M = p->M, R = p->R, n = p->n, q = p->q;
    const int P = R * q, nc = N - nt, ncons = R * (n + 1);
    size_t total = 0;
    const size_t sizes[] = {
        (size_t)(M + 1) * N, (size_t)M * N, (size_t)M * N, (size_t)M * N, (size_t)M * nt,
        (size_t)R * N, (size_t)R * N, (size_t)N, (size_t)p->U * p->npu,
        (size_t)P * P, (size_t)P, (size_t)P, (size_t)P,
        (size_t)(q > 1 ? q : 1) * nt + N, (size_t)N, (size_t)N, (size_t)R * nt, (size_t)M * nt,
        (size_t)M * 3, (size_t)M, (size_t)M * N, (size_t)n * N + (size_t)R,
        /* the data, copied to 32-byte aligned rows (no load splits a cache line) */
        (size_t)(n + 1) * N, (size_t)p->npu * nt, (size_t)q * nt, (size_t)q * nt, (size_t)N};
    const int nsizes = (int)(sizeof sizes / sizeof sizes[0]);
    for (int k = 0; k < nsizes; k++) total += (sizes[k] + 3) & ~(size_t)3;
    double *pool = aligned_alloc(32, sizeof(double) * (total + 4));
    if (pool == NULL) return TSLA_NOMEM;
    double *cur = pool;
    work_t W;
    double *Zc, *PuT, *XaT, *XaYT, *y;
    double **slots[] = {&W.mu, &W.t, &W.L, &W.u, &W.v, &W.w, &W.wbar, &W.invs, &W.C,
                        &W.A, &W.d, &W.phi, &W.dphi, &W.scratch, &W.yhat, &W.e,
                        &W.H, &W.D, &W.grad, &W.r, &W.xr, &W.pre,
                        &Zc, &PuT, &XaT, &XaYT, &y};
    for (int k = 0; k < nsizes; k++) *slots[k] = take(&cur, sizes[k]);
    W.from = (int *)(W.pre + (size_t)n * N); /* R ints in R doubles */
    for (int j = 0; j < R; j++) {
        int from = 0;
        if (j > 0)
            while (from < n - 1 && p->gather[from * R + j] == p->gather[from * R + j - 1]) from++;
        W.from[j] = from;
    }
    problem_t aligned = *problem;
    memcpy(Zc, p->Zc, sizeof(double) * (size_t)(n + 1) * N);
    memcpy(PuT, p->PuT, sizeof(double) * (size_t)p->npu * nt);
    memcpy(XaT, p->XaT, sizeof(double) * (size_t)q * nt);
    memcpy(XaYT, p->XaYT, sizeof(double) * (size_t)q * nt);
    memcpy(y, p->y, sizeof(double) * (size_t)N);
    aligned.Zc = Zc;
    aligned.PuT = PuT;
    aligned.XaT = XaT;
    aligned.XaYT = XaYT;
    aligned.y = y;
    p = &aligned;
    /* per MF row: the centred values of its input (xr) and that input's centring (r) */
    for (int c = 0; c < M; c++) {
        int input = -1;
        for (int i = 0; i < n && input < 0; i++)
            for (int j = 0; j < R; j++)
                if (p->gather[i * R + j] == c + 1) { input = i; break; }
        if (input < 0) { /* an MF no rule uses: the numpy loop from epoch 1 */
            free(pool);
            out->epochs_run = 0;
            out->fallback_epoch = 1;
            return TSLA_FALLBACK;
        }
        memcpy(W.xr + (size_t)c * N, p->Zc + (size_t)input * N, sizeof(double) * N);
        W.r[c] = p->xc[input];
    }
    double *params = out->params, *cons = out->cons;
    double best_tr = INFINITY, best_ck = INFINITY;
    double ss = p->step_size;
    int last_dec = 0, last_inc = 0, status = TSLA_OK;
    out->epochs_run = 0;
    out->stop_reason = 0;
    out->best_train_epoch = out->best_check_epoch = 0;
    out->fallback_epoch = 0;
    out->refinements = 0;
    for (int epoch = 1; epoch <= p->epochs; epoch++) {
        const int grad = epoch < p->epochs;
        PHASE_START();
        if (forward(p, params, &W, grad) || consequents(p, &W, cons, &out->refinements)) {
            out->fallback_epoch = epoch;
            status = TSLA_FALLBACK;
            break;
        }
        /* yhat = sum_j wbar_j f_j, f_j = cons_j . zc (f_j of the training rows into H,
           for the gradient), e = y - yhat */
        mix(W.wbar, N, R, cons, n + 1, n + 1, p->Zc, N, nt, W.yhat, W.H, nt);
        mix(W.wbar + nt, N, R, cons, n + 1, n + 1, p->Zc + nt, N, N - nt, W.yhat + nt, NULL, 0);
        double et = 0.0, ec = 0.0;
        for (int s = 0; s < N; s++) W.e[s] = p->y[s] - W.yhat[s];
        for (int s = 0; s < nt; s++) et += W.e[s] * W.e[s];
        for (int s = nt; s < N; s++) ec += W.e[s] * W.e[s];
        const double e_tr = sqrt(et / nt);
        const double e_ck = (p->has_check && nc > 0) ? sqrt(ec / nc) : NAN;
        out->train_rmse[epoch - 1] = e_tr;
        out->check_rmse[epoch - 1] = e_ck;
        out->steps[epoch - 1] = ss;
        out->epochs_run = epoch;
        if (e_tr < best_tr) {
            best_tr = e_tr;
            out->best_train_epoch = epoch;
            memcpy(out->best_train_params, params, sizeof(double) * 3 * M);
            memcpy(out->best_train_cons, cons, sizeof(double) * ncons);
        }
        if (p->has_check && e_ck < best_ck) {
            best_ck = e_ck;
            out->best_check_epoch = epoch;
            memcpy(out->best_check_params, params, sizeof(double) * 3 * M);
            memcpy(out->best_check_cons, cons, sizeof(double) * ncons);
        }
        if (p->callback != NULL && p->callback(epoch, e_tr, e_ck, ss) != 0) {
            status = TSLA_STOPPED;
            break;
        }
        if (e_tr <= p->error_goal) {
            out->stop_reason = 1;
            break;
        }
        if (epoch == p->epochs) break;
        PHASE_END(PH_OUTPUT);
        const double sq = premise_gradient(p, params, &W);
        PHASE_END(PH_GRADIENT);
        const double norm = sqrt(sq);
        if (norm > 0.0 && isfinite(norm)) {
            const double k = ss / norm;
            for (int c = 0; c < M; c++) {
                for (int m = 0; m < 3; m++) params[3 * c + m] -= k * W.grad[3 * c + m];
                double *w = params + 3 * c; /* keep a / sigma away from 0 */
                if (fabs(w[0]) < 1e-12) w[0] = w[0] < 0.0 ? -1e-12 : 1e-12;
            }
        }
        ss = update_step(out->train_rmse, epoch - 1, ss, &last_dec, &last_inc, p);
        PHASE_END(PH_STEP);
    }
    free(pool);
    return status;
}
