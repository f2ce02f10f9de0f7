/* space_brdf.c: MERL tabulated BRDFs (Matusik et al. 2003) and their
 * interpolation in the perceptual space, streamed chunk by chunk (paper §6.1:
 * "the 4M measured BRDF data in the same format as the MERL dataset").
 * See space.h. */
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "space.h"
#include "xstr.h"

/* Doubles per chunk and file: 64 Ki doubles = 512 KiB, so 100 files hold
 * 50 MiB at once at most, whatever the BRDFs' size. */
#define CHUNK 65536

/* The header and dims of an open file, checked against its size. */
static int read_header(FILE *f, const char *path, MerlHeader *h, char **errmsg)
{
    struct stat st;
    if (fread(h->dims, sizeof(int32_t), 3, f) != 3) {
        put_err(errmsg, "%s: not a MERL .binary (shorter than its 12-byte header)", path);
        return -1;
    }
    for (int k = 0; k < 3; k++)
        if (h->dims[k] < 1 || h->dims[k] > 100000) {
            put_err(errmsg, "%s: not a MERL .binary (dimension %d is %d)", path, k + 1,
                    (int)h->dims[k]);
            return -1;
        }
    h->samples = (size_t)h->dims[0] * (size_t)h->dims[1] * (size_t)h->dims[2];
    if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
        put_err(errmsg, "%s: not a regular file", path);
        return -1;
    }
    unsigned long long want = 12ULL + 3ULL * h->samples * sizeof(double);
    if ((unsigned long long)st.st_size != want) {
        put_err(errmsg, "%s: %lld bytes, but dims %d x %d x %d need %llu", path,
                (long long)st.st_size, (int)h->dims[0], (int)h->dims[1], (int)h->dims[2], want);
        return -1;
    }
    return 0;
}

int merl_header(const char *path, MerlHeader *h, char **errmsg)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        put_err(errmsg, "%s: %s", path, strerror(errno));
        return -1;
    }
    int rc = read_header(f, path, h, errmsg);
    fclose(f);
    return rc;
}

int merl_read(const char *path, MerlHeader *h, double **data, char **errmsg)
{
    *data = NULL;
    FILE *f = fopen(path, "rb");
    if (!f) {
        put_err(errmsg, "%s: %s", path, strerror(errno));
        return -1;
    }
    int rc = -1;
    if (read_header(f, path, h, errmsg) < 0)
        goto cleanup;
    *data = malloc(3 * h->samples * sizeof(double));
    if (!*data) {
        put_err(errmsg, "%s: out of memory", path);
        goto cleanup;
    }
    if (fread(*data, sizeof(double), 3 * h->samples, f) != 3 * h->samples) {
        put_err(errmsg, "%s: short read", path);
        free(*data);
        *data = NULL;
        goto cleanup;
    }
    rc = 0;
cleanup:
    fclose(f);
    return rc;
}

int merl_write(const char *path, const int32_t dims[3], const double *data, char **errmsg)
{
    size_t samples = (size_t)dims[0] * (size_t)dims[1] * (size_t)dims[2];
    FILE *f = fopen(path, "wb");
    if (!f) {
        put_err(errmsg, "%s: %s", path, strerror(errno));
        return -1;
    }
    int ok = fwrite(dims, sizeof(int32_t), 3, f) == 3 &&
             fwrite(data, sizeof(double), 3 * samples, f) == 3 * samples;
    if (fclose(f) != 0 || !ok) {
        put_err(errmsg, "%s: write failed", path);
        unlink(path);
        return -1;
    }
    return 0;
}

int space_brdf_write(const char *const *paths, int n, const double *w, FILE *out,
                     size_t *bytes, char **errmsg)
{
    if (bytes)
        *bytes = 0;
    if (n < 1) {
        put_err(errmsg, "BRDF interpolation: no files");
        return -1;
    }
    FILE **in = calloc((size_t)n, sizeof *in);
    double *buf = malloc(CHUNK * sizeof(double)), *acc = malloc(CHUNK * sizeof(double));
    int rc = -1;
    MerlHeader h0 = {{0, 0, 0}, 0};
    if (!in || !buf || !acc) {
        put_err(errmsg, "BRDF interpolation: out of memory");
        goto cleanup;
    }
    for (int i = 0; i < n; i++) {
        MerlHeader h;
        in[i] = fopen(paths[i], "rb");
        if (!in[i]) {
            put_err(errmsg, "%s: %s", paths[i], strerror(errno));
            goto cleanup;
        }
        if (read_header(in[i], paths[i], &h, errmsg) < 0)
            goto cleanup;
        if (i == 0)
            h0 = h;
        else if (memcmp(h.dims, h0.dims, sizeof h.dims)) {
            put_err(errmsg, "%s: dims %d x %d x %d differ from %s's %d x %d x %d", paths[i],
                    (int)h.dims[0], (int)h.dims[1], (int)h.dims[2], paths[0], (int)h0.dims[0],
                    (int)h0.dims[1], (int)h0.dims[2]);
            goto cleanup;
        }
    }
    if (fwrite(h0.dims, sizeof(int32_t), 3, out) != 3)
        goto write_failed;
    /* Σ_i w_i BRDF_i (Eq. 10 with Z the BRDFs), one chunk of every file at a time */
    for (size_t done = 0, total = 3 * h0.samples; done < total;) {
        size_t m = total - done < CHUNK ? total - done : CHUNK;
        memset(acc, 0, m * sizeof(double));
        for (int i = 0; i < n; i++) {
            if (fread(buf, sizeof(double), m, in[i]) != m) {
                put_err(errmsg, "%s: short read", paths[i]);
                goto cleanup;
            }
            double wi = w[i];
            for (size_t q = 0; q < m; q++)
                acc[q] += wi * buf[q];
        }
        if (fwrite(acc, sizeof(double), m, out) != m)
            goto write_failed;
        done += m;
    }
    if (fflush(out) != 0)
        goto write_failed;
    if (bytes)
        *bytes = 12 + 3 * h0.samples * sizeof(double);
    rc = 0;
    goto cleanup;
write_failed:
    put_err(errmsg, "BRDF interpolation: write failed: %s", strerror(errno));
cleanup:
    for (int i = 0; in && i < n; i++)
        if (in[i])
            fclose(in[i]);
    free(in);
    free(buf);
    free(acc);
    return rc;
}

int space_brdf_export(const char *const *paths, int n, const double *w, const char *out_path,
                      char **errmsg)
{
    FILE *f = fopen(out_path, "wb");
    if (!f) {
        put_err(errmsg, "%s: %s", out_path, strerror(errno));
        return -1;
    }
    int rc = space_brdf_write(paths, n, w, f, NULL, errmsg);
    if (fclose(f) != 0 && rc == 0) {
        put_err(errmsg, "%s: write failed", out_path);
        rc = -1;
    }
    if (rc < 0)
        unlink(out_path);
    return rc;
}
