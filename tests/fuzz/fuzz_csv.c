/* fuzz_csv.c: libFuzzer harness for the CSV writer and reader (server/core/csv.c).
 * Byte 0 even: the rest is read as CSV text (no crash, no leak, line numbers
 * never go back). Byte 0 odd: a round trip: the rest is split into records at
 * 0x01 bytes and into fields at 0x02 bytes, written with csv_field/csv_end,
 * and read back: the reader must return exactly the same fields (records of a
 * single empty field are blank lines and skipped, as the reader documents). */
#define _DEFAULT_SOURCE 1 /* strsep */
#include "fuzz_util.h"

#include "csv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    char *text = fuzz_cstr(data + 1, size - 1);
    if (!(data[0] & 1)) {
        CsvReader r;
        csv_reader_init(&r, text);
        char *err = NULL;
        int rc, last = 0;
        while ((rc = csv_next(&r, &err)) == 1) {
            FUZZ_CHECK(r.n_fields >= 1 && r.line >= last);
            last = r.line;
        }
        FUZZ_CHECK(rc == 0 || err != NULL);
        free(err);
        csv_reader_free(&r);
        free(text);
        return 0;
    }
    /* Round trip. Fields cannot hold NUL (C strings): the text was cut there. */
    Buf out = {0};
    char *recs[64];
    int nrec = 0;
    for (char *p = text, *rec; nrec < 64 && (rec = strsep(&p, "\x01"));)
        recs[nrec++] = rec;
    char *fields[64][16];
    int nf[64];
    int kept = 0;
    for (int i = 0; i < nrec; i++) {
        nf[kept] = 0;
        for (char *p = recs[i], *f; nf[kept] < 16 && (f = strsep(&p, "\x02"));)
            fields[kept][nf[kept]++] = f;
        if (nf[kept] == 1 && !fields[kept][0][0])
            continue; /* a blank line: the reader skips it */
        for (int k = 0; k < nf[kept]; k++)
            csv_field(&out, fields[kept][k], k == 0);
        csv_end(&out);
        kept++;
    }
    size_t len = 0;
    char *csv = buf_take(&out, &len);
    FUZZ_CHECK(csv != NULL);
    CsvReader r;
    csv_reader_init(&r, csv);
    char *err = NULL;
    for (int i = 0; i < kept; i++) {
        int rc = csv_next(&r, &err);
        if (rc != 1)
            fprintf(stderr, "record %d: rc %d (%s)\n", i, rc, err ? err : "");
        FUZZ_CHECK(rc == 1);
        if (r.n_fields != nf[i])
            fprintf(stderr, "record %d: %d fields read, %d written\n", i, r.n_fields, nf[i]);
        FUZZ_CHECK(r.n_fields == nf[i]);
        for (int k = 0; k < nf[i]; k++)
            FUZZ_CHECK(!strcmp(r.fields[k], fields[i][k]));
    }
    FUZZ_CHECK(csv_next(&r, &err) == 0);
    csv_reader_free(&r);
    free(csv);
    free(text);
    return 0;
}
