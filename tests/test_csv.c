/* test_csv.c: CSV quoting on write and the reader's quoted fields, CRLF,
 * blank lines, BOM and malformed input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "csv.h"

static void writes_rfc4180(void **state)
{
    (void)state;
    Buf b = {0};
    csv_field(&b, "plain", 1);
    csv_field(&b, "a,b", 0);
    csv_field(&b, "say \"hi\"", 0);
    csv_field(&b, "two\nlines", 0);
    csv_field(&b, NULL, 0);
    csv_int(&b, -42, 0);
    csv_num(&b, 0.125, 0);
    csv_num(&b, 0.0 / 0.0, 0);
    csv_end(&b);
    size_t len = 0;
    char *s = buf_take(&b, &len);
    assert_string_equal(s, "plain,\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\",,-42,0.125,\r\n");
    assert_int_equal(len, strlen(s));
    free(s);
    Buf e = {0};
    s = buf_take(&e, &len);
    assert_string_equal(s, "");
    assert_int_equal(len, 0);
    free(s);
}

static void round_trip_through_reader(void **state)
{
    (void)state;
    Buf b = {0};
    const char *vals[] = {"x", "a,b", "q\"q", "l1\r\nl2", ""};
    for (int i = 0; i < 5; i++)
        csv_field(&b, vals[i], i == 0);
    csv_end(&b);
    char *text = buf_take(&b, NULL);
    CsvReader r;
    char *err = NULL;
    csv_reader_init(&r, text);
    assert_int_equal(csv_next(&r, &err), 1);
    assert_int_equal(r.n_fields, 5);
    for (int i = 0; i < 5; i++)
        assert_string_equal(r.fields[i], vals[i]);
    assert_int_equal(csv_next(&r, &err), 0);
    csv_reader_free(&r);
    free(text);
}

static void reader_skips_blank_lines_and_bom(void **state)
{
    (void)state;
    CsvReader r;
    char *err = NULL;
    csv_reader_init(&r, "\xEF\xBB\xBFhead,near,far\n\n1,2,3\r\n\r\n4,5,6");
    assert_int_equal(csv_next(&r, &err), 1);
    assert_string_equal(r.fields[0], "head");
    assert_int_equal(r.line, 1);
    assert_int_equal(csv_next(&r, &err), 1);
    assert_string_equal(r.fields[2], "3");
    assert_int_equal(r.line, 3);
    assert_int_equal(csv_next(&r, &err), 1);
    assert_string_equal(r.fields[0], "4");
    assert_string_equal(r.fields[2], "6");
    assert_int_equal(r.line, 5);
    assert_int_equal(csv_next(&r, &err), 0);
    csv_reader_free(&r);
}

static void reader_reports_malformed_records(void **state)
{
    (void)state;
    CsvReader r;
    char *err = NULL;
    csv_reader_init(&r, "a,b\n\"open,c\n");
    assert_int_equal(csv_next(&r, &err), 1);
    assert_int_equal(csv_next(&r, &err), -1);
    assert_non_null(strstr(err, "line 2"));
    assert_non_null(strstr(err, "unterminated"));
    free(err);
    csv_reader_free(&r);
    err = NULL;
    csv_reader_init(&r, "\"ab\"x,c\n");
    assert_int_equal(csv_next(&r, &err), -1);
    assert_non_null(strstr(err, "after a closing quote"));
    free(err);
    csv_reader_free(&r);
}

/* Found by tests/fuzz/fuzz_csv: a field starting with a byte order mark,
 * written unquoted as the first field, lost the mark when read back. */
static void fuzz_regress_leading_bom_survives_round_trip(void **state)
{
    (void)state;
    Buf b = {0};
    csv_field(&b, "\xEF\xBB\xBF" "a", 1);
    csv_field(&b, "b", 0);
    csv_end(&b);
    char *text = buf_take(&b, NULL);
    assert_string_equal(text, "\"\xEF\xBB\xBF" "a\",b\r\n");
    CsvReader r;
    char *err = NULL;
    csv_reader_init(&r, text);
    assert_int_equal(csv_next(&r, &err), 1);
    assert_int_equal(r.n_fields, 2);
    assert_string_equal(r.fields[0], "\xEF\xBB\xBF" "a");
    csv_reader_free(&r);
    free(text);
}

/* Found by tests/fuzz/fuzz_import: records ended by a lone CR (old Mac files)
 * all got the same line number, so errors pointed at the wrong line. */
static void fuzz_regress_lone_cr_counts_as_a_line(void **state)
{
    (void)state;
    CsvReader r;
    char *err = NULL;
    csv_reader_init(&r, "a,b\rc,\"x\ry\"\r\ne\n\"bad\"q");
    assert_int_equal(csv_next(&r, &err), 1);
    assert_int_equal(r.line, 1);
    assert_int_equal(csv_next(&r, &err), 1);
    assert_int_equal(r.line, 2);
    assert_string_equal(r.fields[1], "x\ry");
    assert_int_equal(csv_next(&r, &err), 1);
    assert_int_equal(r.line, 4); /* the quoted lone CR was line 2's end */
    assert_string_equal(r.fields[0], "e");
    assert_int_equal(csv_next(&r, &err), -1);
    assert_non_null(strstr(err, "line 5"));
    free(err);
    csv_reader_free(&r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(writes_rfc4180),
        cmocka_unit_test(round_trip_through_reader),
        cmocka_unit_test(reader_skips_blank_lines_and_bom),
        cmocka_unit_test(reader_reports_malformed_records),
        cmocka_unit_test(fuzz_regress_leading_bom_survives_round_trip),
        cmocka_unit_test(fuzz_regress_lone_cr_counts_as_a_line),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
