/* fuzz_import.c: libFuzzer harness for import_parse (server/study/import.c) and so
 * the CSV reader (server/core/csv.c) under it. Byte 0 picks the format (bit 0:
 * classic or salmon); the rest is the file's text, cut at its first NUL as a
 * C string would be. Properties: no crash or leak; on success every row has
 * three distinct indices below n_ids and a positive line number, in order;
 * on failure there is a message. */
#include "fuzz_util.h"

#include "import.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char *const ids[] = {"s0", "s1", "s2", "3", "chrome-steel", "x y"};
    if (size < 1)
        return 0;
    ImportFormat fmt = (data[0] & 1) ? IMPORT_SALMON : IMPORT_CLASSIC;
    char *text = fuzz_cstr(data + 1, size - 1);
    ImportRow *rows = NULL;
    int n = -1;
    char *err = NULL;
    int rc = import_parse(text, fmt, ids, 6, &rows, &n, &err);
    if (rc != 0) {
        FUZZ_CHECK(err != NULL && rows == NULL && n == 0);
    } else {
        FUZZ_CHECK(err == NULL && n > 0 && rows);
        int last = 0;
        for (int i = 0; i < n; i++) {
            const ImportRow *r = &rows[i];
            FUZZ_CHECK(r->head >= 0 && r->head < 6 && r->near >= 0 && r->near < 6 && r->far >= 0 &&
                       r->far < 6);
            FUZZ_CHECK(r->head != r->near && r->head != r->far && r->near != r->far);
            FUZZ_CHECK(r->line > last);
            last = r->line;
        }
    }
    free(err);
    import_rows_free(rows, n > 0 ? n : 0);
    free(text);
    return 0;
}
