/* test_responses_io.c: the four response formats, name mapping, aggregation, errors. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "responses_io.h"

static char *write_tmp(const char *text)
{
    char *path = strdup("/tmp/triad-test-resp-XXXXXX");
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    assert_int_equal(write(fd, text, strlen(text)), (ssize_t)strlen(text));
    close(fd);
    return path;
}

static const Triplet *find(const ResponseSet *rs, int i, int j, int k, TripletKind kind)
{
    for (size_t q = 0; q < rs->count; q++)
        if (rs->t[q].i == i && rs->t[q].j == j && rs->t[q].k == k && rs->t[q].kind == kind)
            return &rs->t[q];
    return NULL;
}

static void export_csv_filters_and_maps(void **state)
{
    (void)state;
    char *p = write_tmp(
        "session,worker_id,assignment_id,hit_id,batch,trial_index,kind,stimulus_0,stimulus_1,"
        "stimulus_2,chosen_a,chosen_b,odd,rt_ms,served_at,answered_at,outcome,rejected,extra\n"
        "s1,w1,a1,h1,1,0,test,brass,chrome,gold,chrome,brass,gold,3100,t,t,accepted,0,x\n"
        "s1,w1,a1,h1,1,1,test,brass,chrome,gold,brass,chrome,gold,3100,t,t,accepted,0,x\n"
        "s1,w1,a1,h1,1,2,validation,brass,chrome,gold,brass,chrome,gold,3100,t,t,accepted,0,x\n"
        "s2,w2,a2,h2,1,0,test,brass,chrome,gold,gold,\"brass\",chrome,3100,t,t,rejected_validation,1,x\n"
        "s3,w3,a3,h3,1,0,test,brass,chrome,zinc,zinc,chrome,brass,3100,t,t,accepted,0,x\n");
    ResponseSet rs;
    char *err = NULL;
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), 0);
    /* alphabetical: brass 0, chrome 1, gold 2, zinc 3 (gold appears only as odd) */
    assert_int_equal(rs.n, 4);
    assert_string_equal(rs.ids[0], "brass");
    assert_string_equal(rs.ids[3], "zinc");
    assert_int_equal(rs.skipped, 2);
    assert_int_equal(rs.count, 2);
    assert_true(rs.responses == 3);
    const Triplet *a = find(&rs, 0, 1, 2, TRIPLET_ODD);
    assert_non_null(a);
    assert_true(a->w == 2); /* the two orders of the same pair merged */
    assert_non_null(find(&rs, 1, 3, 0, TRIPLET_ODD));
    responses_free(&rs);
    /* with the config's id list the positions count */
    const char *ids[] = {"zinc", "gold", "chrome", "brass"};
    assert_int_equal(responses_read(p, RESP_EXPORT, ids, 4, &rs, &err), 0);
    assert_non_null(find(&rs, 2, 3, 1, TRIPLET_ODD));
    responses_free(&rs);
    const char *few[] = {"brass", "chrome"};
    assert_int_equal(responses_read(p, RESP_EXPORT, few, 2, &rs, &err), -1);
    assert_non_null(strstr(err, "not in the id list"));
    free(err);
    unlink(p);
    free(p);
    /* numeric-looking export ids still sort as text: "10" < "9" */
    p = write_tmp("kind,chosen_a,chosen_b,odd,rejected,outcome\ntest,9,10,2,0,accepted\n");
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.n, 3);
    assert_string_equal(rs.ids[0], "10");
    assert_non_null(find(&rs, 0, 2, 1, TRIPLET_ODD));
    responses_free(&rs);
    unlink(p);
    free(p);
}

static void plain_csv_formats(void **state)
{
    (void)state;
    char *p = write_tmp("i,j,k\n0,1,2\n1,0,2\r\n# comment\n\n3,2,1\n");
    ResponseSet rs;
    char *err = NULL;
    assert_int_equal(responses_read(p, RESP_ODD, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.n, 4);
    assert_int_equal(rs.count, 2);
    assert_true(find(&rs, 0, 1, 2, TRIPLET_ODD)->w == 2);
    assert_non_null(find(&rs, 2, 3, 1, TRIPLET_ODD));
    responses_free(&rs);
    /* the same file as classic triplets: head 1 near 0 is not merged with head 0 near 1 */
    assert_int_equal(responses_read(p, RESP_CLASSIC, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.count, 3);
    assert_non_null(find(&rs, 1, 0, 2, TRIPLET_CLASSIC));
    responses_free(&rs);
    unlink(p);
    free(p);
    /* names, no header: alphabetical */
    p = write_tmp("head,near,far\ncat,dog,fish\nfish,cat,dog\n");
    assert_int_equal(responses_read(p, RESP_CLASSIC, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.n, 3);
    assert_non_null(find(&rs, 0, 1, 2, TRIPLET_CLASSIC));
    assert_non_null(find(&rs, 2, 0, 1, TRIPLET_CLASSIC));
    responses_free(&rs);
    unlink(p);
    free(p);
    /* errors name the line */
    p = write_tmp("0,1,2\n0,1\n");
    assert_int_equal(responses_read(p, RESP_ODD, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, ":2:"));
    free(err);
    unlink(p);
    free(p);
    p = write_tmp("0,1,1\n");
    assert_int_equal(responses_read(p, RESP_ODD, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "twice"));
    free(err);
    unlink(p);
    free(p);
    assert_int_equal(responses_read("/nonexistent/file.csv", RESP_ODD, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "/nonexistent/file.csv"));
    free(err);
}

static void merl_json_votes(void **state)
{
    (void)state;
    char *p = write_tmp("{\"answers\": [[2, 0, 1], [0, 1, 3]], \"agreement\": [[3, 1], [0, 4]],"
                        " \"answers_diff\": []}");
    ResponseSet rs;
    char *err = NULL;
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.n, 4);
    assert_true(rs.responses == 8);
    assert_int_equal(rs.count, 3);
    assert_true(find(&rs, 2, 0, 1, TRIPLET_CLASSIC)->w == 3);
    assert_true(find(&rs, 2, 1, 0, TRIPLET_CLASSIC)->w == 1);
    assert_true(find(&rs, 0, 3, 1, TRIPLET_CLASSIC)->w == 4);
    assert_null(find(&rs, 0, 1, 3, TRIPLET_CLASSIC)); /* zero votes: no record */
    responses_free(&rs);
    unlink(p);
    free(p);
    p = write_tmp("{\"answers\": [[0, 1]], \"agreement\": [[1, 0]]}");
    assert_int_equal(responses_read(p, RESP_MERL, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "answers[0]"));
    free(err);
    unlink(p);
    free(p);
    p = write_tmp("{\"answers\": [[0, 1, 2]]");
    assert_int_equal(responses_read(p, RESP_MERL, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "JSON"));
    free(err);
    unlink(p);
    free(p);
    assert_int_equal(responses_format_parse("merl"), RESP_MERL);
    assert_int_equal(responses_format_parse("nope"), -1);
}

static void aggregate_merges_and_drops(void **state)
{
    (void)state;
    Triplet t[5] = {{1, 0, 2, TRIPLET_ODD, 1}, {0, 1, 2, TRIPLET_ODD, 2},
                    {0, 1, 2, TRIPLET_CLASSIC, 1}, {3, 1, 2, TRIPLET_ODD, 0},
                    {1, 0, 2, TRIPLET_CLASSIC, 1}};
    size_t n = 5;
    responses_aggregate(t, &n);
    assert_int_equal(n, 3);
    assert_true(t[0].kind == TRIPLET_ODD && t[0].i == 0 && t[0].j == 1 && t[0].w == 3);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(export_csv_filters_and_maps),
        cmocka_unit_test(plain_csv_formats),
        cmocka_unit_test(merl_json_votes),
        cmocka_unit_test(aggregate_merges_and_drops),
    };
    return cmocka_run_group_tests_name("responses_io", tests, NULL, NULL);
}
