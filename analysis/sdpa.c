/* sdpa.c: writing the GNMDS program in SDPA format and running CSDP on it. */
#include "sdpa.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "responses_io.h"
#include "xstr.h"

typedef struct {
    int i, j;
    double v;
} Ent;

/* Adds v at (i,j), i ≤ j, merging repeats; e holds *ne entries. */
static void ent_add(Ent *e, int *ne, int i, int j, double v)
{
    if (i > j) {
        int t = i;
        i = j;
        j = t;
    }
    for (int q = 0; q < *ne; q++)
        if (e[q].i == i && e[q].j == j) {
            e[q].v += v;
            return;
        }
    e[(*ne)++] = (Ent){i, j, v};
}

/* D_ab = K_aa + K_bb - 2 K_ab (Eq. 2); an SDPA off-diagonal entry counts twice. */
static void ent_dist(Ent *e, int *ne, int a, int b, double sign)
{
    ent_add(e, ne, a, a, sign);
    ent_add(e, ne, b, b, sign);
    ent_add(e, ne, a, b, -sign);
}

int sdpa_write(const char *path, int n, const Triplet *t, size_t count, double lambda,
               char **errmsg)
{
    int rc = -1;
    FILE *f = NULL;
    Triplet *r = malloc((count ? count : 1) * sizeof(Triplet));
    if (!r) {
        put_err(errmsg, "sdpa: out of memory");
        return -1;
    }
    memcpy(r, t, count * sizeof(Triplet));
    responses_aggregate(r, &count);
    size_t rows = 0;
    for (size_t q = 0; q < count; q++) {
        if (r[q].i < 0 || r[q].j < 0 || r[q].k < 0 || r[q].i >= n || r[q].j >= n || r[q].k >= n) {
            put_err(errmsg, "sdpa: response %zu has an index outside [0, %d)", q, n);
            goto cleanup;
        }
        rows += r[q].kind == TRIPLET_ODD ? 2 : 1;
    }
    f = fopen(path, "w");
    if (!f) {
        put_err(errmsg, "%s: %s", path, strerror(errno));
        goto cleanup;
    }
    int centre = lambda == 0;
    size_t m = rows + (size_t)centre;
    size_t lp = count + rows;
    fprintf(f, "\"triad GNMDS (Eq. 7-8): n=%d responses=%zu lambda=%.17g\"\n", n, count, lambda);
    fprintf(f, "%zu\n%d\n%d %s%zu\n", m, lp ? 2 : 1, n, lp ? "-" : "", lp);
    if (!lp)
        fprintf(f, "\n");
    for (size_t q = 0; q < rows; q++)
        fprintf(f, "1%c", q + 1 < m ? ' ' : '\n');
    if (centre)
        fprintf(f, "0\n");
    /* objective: -λ I on K, -w on each ξ */
    if (lambda != 0)
        for (int a = 0; a < n; a++)
            fprintf(f, "0 1 %d %d %.17g\n", a + 1, a + 1, -lambda);
    for (size_t q = 0; q < count; q++)
        fprintf(f, "0 2 %zu %zu %.17g\n", q + 1, q + 1, -r[q].w);
    size_t row = 0;
    for (size_t q = 0; q < count; q++) {
        const Triplet *x = &r[q];
        int nc = x->kind == TRIPLET_ODD ? 2 : 1;
        for (int c = 0; c < nc; c++) {
            Ent e[12];
            int ne = 0;
            /* ODD: D_jk - D_ij and D_ik - D_ij; CLASSIC: D_ik - D_ij */
            if (x->kind == TRIPLET_ODD && c == 0)
                ent_dist(e, &ne, x->j, x->k, 1);
            else
                ent_dist(e, &ne, x->i, x->k, 1);
            ent_dist(e, &ne, x->i, x->j, -1);
            row++;
            for (int z = 0; z < ne; z++)
                if (e[z].v != 0)
                    fprintf(f, "%zu 1 %d %d %.17g\n", row, e[z].i + 1, e[z].j + 1, e[z].v);
            fprintf(f, "%zu 2 %zu %zu 1\n", row, q + 1, q + 1);
            fprintf(f, "%zu 2 %zu %zu -1\n", row, count + row, count + row);
        }
    }
    if (centre)
        for (int a = 0; a < n; a++)
            for (int b = a; b < n; b++)
                fprintf(f, "%zu 1 %d %d 1\n", m, a + 1, b + 1);
    if (ferror(f)) {
        put_err(errmsg, "%s: write failed", path);
        goto cleanup;
    }
    rc = 0;
cleanup:
    if (f && fclose(f) != 0 && rc == 0) {
        put_err(errmsg, "%s: write failed", path);
        rc = -1;
    }
    free(r);
    return rc;
}

int sdpa_read_solution(const char *path, int n, double *K, char **errmsg)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        put_err(errmsg, "%s: %s", path, strerror(errno));
        return -1;
    }
    memset(K, 0, (size_t)n * n * sizeof(double));
    char line[512];
    int first = 1, got = 0;
    while (fgets(line, sizeof line, f)) {
        if (first) { /* the y vector */
            first = 0;
            continue;
        }
        int mat, blk, i, j;
        double v;
        if (sscanf(line, "%d %d %d %d %lf", &mat, &blk, &i, &j, &v) != 5)
            continue;
        if (mat != 2 || blk != 1)
            continue;
        if (i < 1 || j < 1 || i > n || j > n) {
            fclose(f);
            put_err(errmsg, "%s: entry (%d, %d) outside the %d x %d block", path, i, j,
                                    n, n);
            return -1;
        }
        K[(size_t)(j - 1) * n + (i - 1)] = v;
        K[(size_t)(i - 1) * n + (j - 1)] = v;
        got++;
    }
    fclose(f);
    if (first) {
        put_err(errmsg, "%s: empty solution file", path);
        return -1;
    }
    (void)got;
    return 0;
}

int csdp_solve(const char *csdp_path, int n, const Triplet *t, size_t count, double lambda,
               double *K, CsdpResult *res, char **errmsg)
{
    int rc = -1;
    char dir[] = "/tmp/triad-csdp-XXXXXX";
    char *prob = NULL, *sol = NULL, *cmd = NULL;
    FILE *p = NULL;
    memset(res, 0, sizeof *res);
    if (access(csdp_path, X_OK) != 0) {
        put_err(errmsg, "csdp: %s is not installed or not executable", csdp_path);
        return -1;
    }
    if (!mkdtemp(dir)) {
        put_err(errmsg, "csdp: mkdtemp: %s", strerror(errno));
        return -1;
    }
    if (!(prob = xasprintf("%s/prob.dat-s", dir)) || !(sol = xasprintf("%s/prob.sol", dir))) {
        put_err(errmsg, "csdp: out of memory");
        goto cleanup;
    }
    if (sdpa_write(prob, n, t, count, lambda, errmsg) != 0)
        goto cleanup;
    if (!(cmd = xasprintf("OMP_NUM_THREADS=1 '%s' '%s' '%s' 2>&1", csdp_path, prob, sol))) {
        put_err(errmsg, "csdp: out of memory");
        goto cleanup;
    }
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    p = popen(cmd, "r");
    if (!p) {
        put_err(errmsg, "csdp: popen: %s", strerror(errno));
        goto cleanup;
    }
    char line[512];
    int have_p = 0, have_d = 0;
    while (fgets(line, sizeof line, p)) {
        double v;
        if (sscanf(line, "Primal objective value: %lf", &v) == 1) {
            res->objective = -v;
            have_p = 1;
        } else if (sscanf(line, "Dual objective value: %lf", &v) == 1) {
            res->dual = -v;
            have_d = 1;
        }
    }
    int st = pclose(p);
    p = NULL;
    clock_gettime(CLOCK_MONOTONIC, &t1);
    res->seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    res->exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    if (!have_p || !have_d || res->exit_code < 0) {
        put_err(errmsg, "csdp: no objective in its output (exit %d)", res->exit_code);
        goto cleanup;
    }
    if (K && sdpa_read_solution(sol, n, K, errmsg) != 0)
        goto cleanup;
    rc = 0;
cleanup:
    if (p)
        pclose(p);
    if (prob)
        unlink(prob);
    if (sol)
        unlink(sol);
    rmdir(dir);
    free(prob);
    free(sol);
    free(cmd);
    return rc;
}
