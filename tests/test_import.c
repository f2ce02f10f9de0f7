/* test_import.c: classic and Salmon triplet CSVs -> stimulus indices, and
 * the errors for bad files. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "import.h"

static const char *const ids[] = {"chrome", "brass", "hematite", "7", "nickel"};

static void classic_with_header_any_order(void **state)
{
    (void)state;
    ImportRow *rows = NULL;
    int n = 0;
    char *err = NULL;
    const char *csv = "far,head,worker_id,near\r\nnickel,chrome,W1,brass\r\n2,1,,0\r\n";
    assert_int_equal(import_parse(csv, IMPORT_CLASSIC, ids, 5, &rows, &n, &err), 0);
    assert_int_equal(n, 2);
    assert_int_equal(rows[0].head, 0);
    assert_int_equal(rows[0].near, 1);
    assert_int_equal(rows[0].far, 4);
    assert_string_equal(rows[0].worker, "W1");
    assert_int_equal(rows[1].head, 1);
    assert_int_equal(rows[1].near, 0);
    assert_int_equal(rows[1].far, 2);
    assert_null(rows[1].worker);
    assert_int_equal(rows[1].line, 3);
    import_rows_free(rows, n);
    /* the other published header names: head,close,far and anchor,positive,negative */
    static const char *const other[] = {"head,close,far\nchrome,brass,nickel\n",
                                        "anchor,positive,negative\nchrome,brass,nickel\n"};
    for (int q = 0; q < 2; q++) {
        assert_int_equal(import_parse(other[q], IMPORT_CLASSIC, ids, 5, &rows, &n, &err), 0);
        assert_int_equal(n, 1);
        assert_int_equal(rows[0].head, 0);
        assert_int_equal(rows[0].near, 1);
        assert_int_equal(rows[0].far, 4);
        import_rows_free(rows, n);
    }
}

static void classic_without_header(void **state)
{
    (void)state;
    ImportRow *rows = NULL;
    int n = 0;
    char *err = NULL;
    /* "7" is an id (index 3), not position 7; 4 is a position. */
    assert_int_equal(import_parse("7,4,0\nbrass,hematite,chrome\n", IMPORT_CLASSIC, ids, 5, &rows,
                                  &n, &err),
                     0);
    assert_int_equal(n, 2);
    assert_int_equal(rows[0].head, 3);
    assert_int_equal(rows[0].near, 4);
    assert_int_equal(rows[0].far, 0);
    assert_int_equal(rows[1].head, 1);
    import_rows_free(rows, n);
}

static void salmon_responses(void **state)
{
    (void)state;
    ImportRow *rows = NULL;
    int n = 0;
    char *err = NULL;
    const char *csv =
        "head,left,right,winner,loser,puid,response_time,network_latency,datetime_received\n"
        "0,1,2,2,1,p-abc,1.5,0.1,2021-03-01T10:00:00\n"
        "4.0,0.0,1.0,0.0,1.0,p-def,2.0,0.1,2021-03-01T10:00:05\n";
    assert_int_equal(import_parse(csv, IMPORT_SALMON, ids, 5, &rows, &n, &err), 0);
    assert_int_equal(n, 2);
    assert_int_equal(rows[0].head, 0);
    assert_int_equal(rows[0].near, 2); /* the winner is closer to the head */
    assert_int_equal(rows[0].far, 1);
    assert_string_equal(rows[0].worker, "p-abc");
    assert_int_equal(rows[1].head, 4);
    assert_int_equal(rows[1].near, 0);
    assert_int_equal(rows[1].far, 1);
    import_rows_free(rows, n);
}

static void bad_files_name_line_and_column(void **state)
{
    (void)state;
    struct {
        const char *csv;
        ImportFormat fmt;
        const char *want;
    } cases[] = {
        {"head,near,far\nchrome,brass,gold\n", IMPORT_CLASSIC, "line 2, column 'far': 'gold'"},
        {"head,near,far\nchrome,brass,9\n", IMPORT_CLASSIC, "index below 5"},
        {"head,near,far\nchrome,chrome,brass\n", IMPORT_CLASSIC, "three different"},
        {"head,near,far\nchrome,brass\n", IMPORT_CLASSIC, "line 2: 2 fields"},
        {"head,near\n0,1\n", IMPORT_CLASSIC, "no 'far' column"},
        {"head,near,far\n", IMPORT_CLASSIC, "no triplets"},
        {"", IMPORT_CLASSIC, "no records"},
        {"0,1,2\n", IMPORT_SALMON, "header naming head, winner and loser"},
        {"head,winner\n0,1\n", IMPORT_SALMON, "no 'loser' column"},
        {"head,near,far\n\"0,1,2\n", IMPORT_CLASSIC, "unterminated"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        ImportRow *rows = NULL;
        int n = 0;
        char *err = NULL;
        assert_int_equal(import_parse(cases[i].csv, cases[i].fmt, ids, 5, &rows, &n, &err), -1);
        assert_null(rows);
        assert_non_null(err);
        if (!strstr(err, cases[i].want))
            fail_msg("case %zu: '%s' does not contain '%s'", i, err, cases[i].want);
        free(err);
    }
    assert_int_equal(import_format_from_name("salmon"), IMPORT_SALMON);
    assert_int_equal(import_format_from_name("classic"), IMPORT_CLASSIC);
    assert_int_equal(import_format_from_name("tsv"), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(classic_with_header_any_order),
        cmocka_unit_test(classic_without_header),
        cmocka_unit_test(salmon_responses),
        cmocka_unit_test(bad_files_name_line_and_column),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
