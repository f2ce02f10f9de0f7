/* fuzz_responses.c: libFuzzer harness for responses_read
 * (analysis/responses_io.c): export CSV, i,j,k, classic and MERL JSON.
 * Byte 0 picks the format (low 3 bits, mod 5: auto, export, odd, classic,
 * merl) and whether an id list is given (bit 3); the rest is the file.
 * Properties: no crash or leak; errors name the file; every record read has
 * three distinct indices below n and a positive weight; the weights add up to
 * the response count. */
#include "fuzz_util.h"

#include <math.h>

#include "responses_io.h"

static char path[128];

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    snprintf(path, sizeof path, "%s/responses.in", fuzz_tmpdir());
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char *const ids[] = {"a", "b", "c", "d", "0", "1", "chrome"};
    if (size < 1)
        return 0;
    ResponseFormat fmt = (ResponseFormat)((data[0] & 7) % 7);
    int with_ids = (data[0] >> 3) & 1;
    fuzz_write(path, data + 1, size - 1);
    ResponseSet rs;
    char *err = NULL;
    int rc = responses_read(path, fmt, with_ids ? ids : NULL, with_ids ? 7 : 0, &rs, &err);
    if (rc != 0) {
        FUZZ_CHECK(err && !strncmp(err, path, strlen(path)));
        free(err);
        return 0;
    }
    FUZZ_CHECK(err == NULL);
    FUZZ_CHECK(rs.n >= 0 && (rs.n == 0 || rs.ids));
    if (with_ids)
        FUZZ_CHECK(rs.n == 7);
    double sum = 0;
    for (size_t q = 0; q < rs.count; q++) {
        const Triplet *t = &rs.t[q];
        FUZZ_CHECK(t->i >= 0 && t->i < rs.n && t->j >= 0 && t->j < rs.n && t->k >= 0 && t->k < rs.n);
        FUZZ_CHECK(t->i != t->j && t->i != t->k && t->j != t->k);
        FUZZ_CHECK(t->w > 0);
        sum += t->w;
    }
    FUZZ_CHECK(fabs(sum - rs.responses) <= 1e-9 * (1 + fabs(rs.responses)) || !isfinite(rs.responses));
    for (int q = 0; q < rs.n; q++)
        FUZZ_CHECK(rs.ids[q] != NULL);
    responses_free(&rs);
    return 0;
}
