/*
 * One output of a grid-partition ANFIS: the scalar evaluation of grid_eval.py in C, for the
 * control loop (built into _cepoch.so by make setup, called through ctypes).
 *
 * The rules are every gbellmf combination in genfis1 order (the last input varies
 * fastest) with unit weights, so the firing strengths are the tensor product of the
 * inputs' membership rows
 *
 *     mu_ik = 1 / (1 + ((x_i - c_ik)^2 / a_ik^2)^b_ik),   w = mu_1 (x) mu_2 (x) ... (x) mu_n,
 *
 * built input by input in place, and the output is the weighted mean of the first-order
 * rule outputs f_j = p_j . x + r_j. A power past the float range gives mu = 0, as in
 * grid_eval.py. No rule firing: the output range's midpoint if every input is finite, else
 * NaN.
 */
#include <math.h>

typedef struct {
    int n;              /* inputs */
    int rules;          /* R = prod nmf */
    const int *nmf;     /* MFs per input, n */
    const double *mf;   /* a, b, c of each MF, input by input: 3 sum(nmf) */
    const double *cons; /* rule by rule: p_1 .. p_n, r: R (n + 1) */
    double mid;         /* the output when no rule fires */
    double *w;          /* scratch: R */
} grid_t;

double tsla_anfis_eval_grid(const grid_t *g, const double *x)
{
    const int n = g->n;
    double *w = g->w;
    const double *p = g->mf;
    int size = 1;
    w[0] = 1.0;
    for (int i = 0; i < n; i++) {
        const int m = g->nmf[i];
        double row[16];
        for (int k = 0; k < m; k++, p += 3) {
            const double t = (x[i] - p[2]) / p[0];
            row[k] = 1.0 / (1.0 + pow(t * t, p[1]));
        }
        for (int j = size - 1; j >= 0; j--) { /* from the back: w[j] is read first */
            const double wj = w[j];
            for (int k = m - 1; k >= 0; k--) w[j * m + k] = wj * row[k];
        }
        size *= m;
    }
    double den = 0.0, num = 0.0;
    const double *c = g->cons;
    for (int j = 0; j < g->rules; j++, c += n + 1) {
        double f = 0.0;
        for (int i = 0; i < n; i++) f += c[i] * x[i];
        num += w[j] * (f + c[n]);
        den += w[j];
    }
    if (den == 0.0) {
        for (int i = 0; i < n; i++)
            if (!isfinite(x[i])) return NAN;
        return g->mid;
    }
    return num / den;
}
