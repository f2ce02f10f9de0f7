/* screen.c: the fair screening rule's statistics (see screen.h). */
#include "screen.h"

#include <math.h>
#include <stdlib.h>

double screen_honest_consistency(double c)
{
    if (!(c >= 0))
        return SCREEN_PRIOR_CONSISTENCY;
    /* Three quarters of the way from chance to the prediction (so at most
     * 0.83): a fit to noisy votes over-states how clear its clearest
     * triplets are. */
    double h = 1.0 / 3 + 0.75 * (c - 1.0 / 3);
    return h < SCREEN_PRIOR_CONSISTENCY ? SCREEN_PRIOR_CONSISTENCY : h;
}

int screen_repeats_min(const double *h, int n)
{
    if (n <= 0)
        return 0;
    double *P = calloc((size_t)n + 1, sizeof *P); /* P[k] = Pr(k consistent) */
    if (!P)
        return 0; /* out of memory: nobody is rejected on the repeats */
    P[0] = 1;
    for (int i = 0; i < n; i++)
        for (int k = i + 1; k >= 0; k--)
            P[k] = (k ? P[k - 1] * h[i] : 0) + P[k] * (1 - h[i]);
    int k = 0;
    double below = P[0]; /* Pr(K <= k) */
    while (k < n && below <= SCREEN_ALPHA_HONEST)
        below += P[++k];
    free(P);
    return k; /* Pr(K < k) <= alpha < Pr(K <= k) */
}

void screen_agree_add(ScreenAgree *a, const double p[3], int answer)
{
    double l[3], m = 0, m2 = 0;
    for (int k = 0; k < 3; k++) {
        double q = (1 - SCREEN_LAPSE) * p[k] + SCREEN_LAPSE / 3;
        l[k] = log(3 * q);
        m += l[k] / 3;
        m2 += l[k] * l[k] / 3;
    }
    double r = 0, r2 = 0;
    for (int k = 0; k < 3; k++) {
        r += p[k] * l[k];
        r2 += p[k] * l[k] * l[k];
    }
    a->mean_ref += r;
    a->var_ref += r2 - r * r > 0 ? r2 - r * r : 0;
    a->s += l[answer];
    a->mean0 += m;
    a->var0 += m2 - m * m > 0 ? m2 - m * m : 0;
    a->n++;
}

int screen_agree_tested(const ScreenAgree *a)
{
    return a->var0 > 1e-9;
}

double screen_agree_min(const ScreenAgree *a)
{
    if (!screen_agree_tested(a))
        return -HUGE_VAL;
    double sd0 = sqrt(a->var0);
    double honest = (a->mean_ref - SCREEN_Z_HONEST * sqrt(a->var_ref) - a->mean0) / sd0;
    return honest < SCREEN_Z_AGREE ? honest : SCREEN_Z_AGREE;
}

double screen_agree_z(const ScreenAgree *a)
{
    return a->var0 > 1e-9 ? (a->s - a->mean0) / sqrt(a->var0) : 0;
}

void screen_reference(const double crowd[3], const double *fit, double p[3])
{
    double tot = crowd[0] + crowd[1] + crowd[2];
    for (int k = 0; k < 3; k++) {
        double prior = fit ? 0.5 * fit[k] + 0.5 / 3 : 1.0 / 3;
        p[k] = (crowd[k] + SCREEN_PRIOR_ANSWERS * prior) / (tot + SCREEN_PRIOR_ANSWERS);
    }
}

int screen_outcome(const int t[3], const int shown[3], int pa, int pb)
{
    if (screen_position_pair(pa, pb) < 0)
        return -1;
    int odd = shown[3 - pa - pb];
    return odd == t[2] ? 0 : odd == t[1] ? 1 : odd == t[0] ? 2 : -1;
}

int screen_position_max(int n)
{
    if (n <= 0)
        return 1;
    /* Pr(Bin(n, 1/3) >= c), summed down from c = n. */
    double tail = 0, lp = n * log(1.0 / 3); /* ln Pr(X = n) */
    int c = n + 1;
    while (c > 0) {
        double next = tail + exp(lp);
        if (3 * next > SCREEN_ALPHA_POSITION)
            break;
        tail = next;
        c--;
        /* Pr(X = c-1) = Pr(X = c) * c / (n - c + 1) * (2/3) / (1/3) */
        lp += log((double)c / (n - c + 1)) + log(2.0);
    }
    int share = (int)ceil(SCREEN_POSITION_SHARE * n);
    return c > share ? c : share;
}

int screen_position_pair(int pa, int pb)
{
    if (pa < 0 || pb < 0 || pa > 2 || pb > 2 || pa == pb)
        return -1;
    return pa + pb - 1; /* (0,1) 0, (0,2) 1, (1,2) 2 */
}
