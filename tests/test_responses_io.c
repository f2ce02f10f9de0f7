/* test_responses_io.c: every response format on small files of real shape, name mapping, aggregation, errors. */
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
    /* the header says i,j,k: reading it as classic triplets is an error, not a guess */
    assert_int_equal(responses_read(p, RESP_CLASSIC, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "header names odd columns"));
    free(err);
    err = NULL;
    unlink(p);
    free(p);
    /* headerless: classic as asked; head 1 near 0 is not merged with head 0 near 1 */
    p = write_tmp("0,1,2\n1,0,2\n0,1,2\n");
    assert_int_equal(responses_read(p, RESP_CLASSIC, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.count, 2);
    assert_int_equal(rs.rows, 3);
    assert_non_null(find(&rs, 1, 0, 2, TRIPLET_CLASSIC));
    responses_free(&rs);
    unlink(p);
    free(p);
    /* names with a header: alphabetical */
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

/* Zappos' published shape: 283,770 headerless "head,close,far" rows. */
static void headerless_csv_needs_a_format(void **state)
{
    (void)state;
    char *p = write_tmp("12,40,7\n12,7,40\n3,40,7\n");
    ResponseSet rs;
    char *err = NULL;
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "ambiguous"));
    assert_non_null(strstr(err, "first row: 12,40,7"));
    assert_non_null(strstr(err, "--format"));
    free(err);
    err = NULL;
    assert_int_equal(responses_read(p, RESP_CLASSIC, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.count, 3); /* no merging: three distinct classic triplets */
    assert_int_equal(rs.format, RESP_CLASSIC);
    char *sum = responses_summary(p, &rs);
    assert_non_null(strstr(sum, "classic (no header, --format classic): 3 rows, 3 responses"));
    free(sum);
    responses_free(&rs);
    /* export and salmon need their header */
    assert_int_equal(responses_read(p, RESP_EXPORT, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "needs a header"));
    free(err);
    unlink(p);
    free(p);
    /* an unknown header is not data either */
    p = write_tmp("query,left,right,picked\n1,2,3,2\n");
    err = NULL;
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "unrecognised CSV header"));
    free(err);
    unlink(p);
    free(p);
}

static void classic_headers_by_name(void **state)
{
    (void)state;
    static const char *const files[] = {
        "head,close,far\n12,40,7\n3,40,7\n",
        "\357\273\277Anchor,Positive,Negative\n12,40,7\n3,40,7\n", /* after a UTF-8 BOM */
        "worker_id,far,head,near\nw1,7,12,40\nw2,7,3,40\n",
        "head,near,far\n12,40,7\n3,40,7\n",
    };
    for (size_t q = 0; q < sizeof files / sizeof files[0]; q++) {
        char *p = write_tmp(files[q]);
        ResponseSet rs;
        char *err = NULL;
        assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), 0);
        assert_int_equal(rs.format, RESP_CLASSIC);
        assert_int_equal(rs.n, 41); /* integer names are indices: no header word became a stimulus */
        assert_int_equal(rs.count, 2);
        assert_non_null(find(&rs, 12, 40, 7, TRIPLET_CLASSIC));
        assert_non_null(find(&rs, 3, 40, 7, TRIPLET_CLASSIC));
        responses_free(&rs);
        /* --format classic agrees with the header */
        assert_int_equal(responses_read(p, RESP_CLASSIC, NULL, 0, &rs, &err), 0);
        responses_free(&rs);
        /* --format odd does not */
        assert_int_equal(responses_read(p, RESP_ODD, NULL, 0, &rs, &err), -1);
        free(err);
        unlink(p);
        free(p);
    }
}

/* Salmon's responses.csv (the dashboard download): indices plus *_html and
 * *_filename columns; winner is the choice nearer the head. */
static void salmon_responses_csv(void **state)
{
    (void)state;
    char *p = write_tmp(
        "puid,head,left,right,winner,loser,sampler,score,response_time,network_latency,"
        "time_received,head_html,left_html,right_html,winner_html,loser_html,head_filename,"
        "left_filename,right_filename,winner_filename,loser_filename,datetime_received\n"
        "p1,0,1,2,2,1,ARR,0.5,1.2,0.1,1700000000,<img src='/static/targets/a.png' />,x,x,x,x,"
        "a.png,b.png,c.png,c.png,b.png,2023-11-14T22:13:20\n"
        "p1,3.0,0.0,1.0,0.0,1.0,ARR,0.5,1.2,0.1,1700000001,x,x,x,x,x,d.png,a.png,b.png,a.png,"
        "b.png,2023-11-14T22:13:21\n"
        "p2,0,1,2,3,1,ARR,0.5,1.2,0.1,1700000002,x,x,x,x,x,a.png,b.png,c.png,d.png,b.png,t\n");
    ResponseSet rs;
    char *err = NULL;
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.format, RESP_SALMON);
    assert_int_equal(rs.rows, 3);
    assert_int_equal(rs.skip[RESP_SKIP_BAD_WINNER], 1); /* winner 3 was not shown */
    assert_int_equal(rs.skipped, 1);
    assert_int_equal(rs.n, 4);
    assert_string_equal(rs.ids[0], "a.png"); /* named by the file's own filename columns */
    assert_string_equal(rs.ids[3], "d.png");
    assert_non_null(find(&rs, 0, 2, 1, TRIPLET_CLASSIC));
    assert_non_null(find(&rs, 3, 0, 1, TRIPLET_CLASSIC));
    char *sum = responses_summary(p, &rs);
    assert_non_null(strstr(sum, "1 rows skipped (1 winner not one of the two choices)"));
    free(sum);
    responses_free(&rs);
    /* with a names list the indices are positions in it */
    const char *ids[] = {"A", "B", "C", "D"};
    assert_int_equal(responses_read(p, RESP_SALMON, ids, 4, &rs, &err), 0);
    assert_string_equal(rs.ids[0], "A");
    assert_non_null(find(&rs, 3, 0, 1, TRIPLET_CLASSIC));
    responses_free(&rs);
    unlink(p);
    free(p);
}

/* NEXT's participant responses (PoolBasedTripletMDS): per-participant lists
 * of queries with target_indices labelled center/left/right, target_winner. */
static void next_json_queries(void **state)
{
    (void)state;
    char *p = write_tmp(
        "{\"participant_responses\": {\"exp_p1\": ["
        "{\"alg_label\": \"Test\", \"target_indices\": ["
        "{\"target_id\": 4, \"label\": \"center\", \"primary_description\": \"egg4.png\"},"
        "{\"target_id\": 1, \"label\": \"left\", \"primary_description\": \"egg1.png\"},"
        "{\"target_id\": 0, \"label\": \"right\", \"primary_description\": \"egg0.png\"}],"
        " \"target_winner\": 0, \"timestamp_query_generated\": \"2016-01-01 00:00:00\"},"
        "{\"target_indices\": ["
        "{\"target_id\": 2, \"label\": \"center\", \"primary_description\": \"egg2.png\"},"
        "{\"target_id\": 3, \"label\": \"left\", \"primary_description\": \"egg3.png\"},"
        "{\"target_id\": 4, \"label\": \"right\", \"primary_description\": \"egg4.png\"}]}],"
        " \"exp_p2\": [{\"target_indices\": ["
        "{\"target_id\": 2, \"label\": \"center\", \"primary_description\": \"egg2.png\"},"
        "{\"target_id\": 3, \"label\": \"left\", \"primary_description\": \"egg3.png\"},"
        "{\"target_id\": 1, \"label\": \"right\", \"primary_description\": \"egg1.png\"}],"
        " \"target_winner\": {\"target_id\": 3}}]}}");
    ResponseSet rs;
    char *err = NULL;
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.format, RESP_NEXT);
    assert_int_equal(rs.rows, 3);
    assert_int_equal(rs.skip[RESP_SKIP_UNANSWERED], 1);
    assert_int_equal(rs.n, 5);
    assert_string_equal(rs.ids[4], "egg4.png");
    assert_non_null(find(&rs, 4, 0, 1, TRIPLET_CLASSIC)); /* center 4 nearer the winner 0 */
    assert_non_null(find(&rs, 2, 3, 1, TRIPLET_CLASSIC));
    responses_free(&rs);
    assert_int_equal(responses_read(p, RESP_MERL, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "JSON is next's"));
    free(err);
    unlink(p);
    free(p);
    /* a bare list, targets as plain ids */
    p = write_tmp("[{\"target_indices\": [{\"target_id\": \"a\", \"label\": \"center\"},"
                  "{\"target_id\": \"b\", \"label\": \"left\"}, {\"target_id\": \"c\","
                  " \"label\": \"right\"}], \"target_winner\": \"c\"}]");
    err = NULL;
    assert_int_equal(responses_read(p, RESP_NEXT, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.n, 3);
    assert_non_null(find(&rs, 0, 2, 1, TRIPLET_CLASSIC));
    responses_free(&rs);
    unlink(p);
    free(p);
    /* a malformed query names itself */
    p = write_tmp("[{\"target_indices\": [{\"target_id\": 1, \"label\": \"left\"}],"
                  " \"target_winner\": 1}]");
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), -1);
    assert_non_null(strstr(err, "query 1"));
    free(err);
    unlink(p);
    free(p);
}

static void names_file(void **state)
{
    (void)state;
    char *p = write_tmp("name\nshoe_a\n# a comment\nshoe_b\n\nshoe_c,extra column\n");
    char **names = NULL, *err = NULL;
    int n = 0;
    assert_int_equal(responses_read_names(p, &names, &n, &err), 0);
    assert_int_equal(n, 3);
    assert_string_equal(names[2], "shoe_c");
    for (int q = 0; q < n; q++)
        free(names[q]);
    free(names);
    unlink(p);
    free(p);
    p = write_tmp("a\nb\na\n");
    assert_int_equal(responses_read_names(p, &names, &n, &err), -1);
    assert_non_null(strstr(err, "twice"));
    free(err);
    unlink(p);
    free(p);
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

/* Only the stimuli seen are kept; the others are listed, and with an id list
 * of whole numbers a whole number is a name, never a position. */
static void unseen_stimuli_are_listed_not_placed(void **state)
{
    (void)state;
    char *p = write_tmp("head,near,far\n0,50,84\n84,0,50\n");
    ResponseSet rs;
    char *err = NULL;
    assert_int_equal(responses_read(p, RESP_AUTO, NULL, 0, &rs, &err), 0);
    assert_int_equal(rs.n, 85); /* what the file's indices span */
    assert_int_equal(responses_drop_unseen(&rs), 0);
    assert_int_equal(rs.n, 3);
    assert_string_equal(rs.ids[0], "0");
    assert_string_equal(rs.ids[1], "50");
    assert_string_equal(rs.ids[2], "84");
    assert_int_equal(rs.n_unseen, 82);
    assert_string_equal(rs.unseen[0], "1");
    assert_string_equal(rs.unseen[81], "83");
    assert_non_null(find(&rs, 0, 1, 2, TRIPLET_CLASSIC));
    assert_non_null(find(&rs, 2, 0, 1, TRIPLET_CLASSIC));
    char *sum = responses_summary(p, &rs);
    assert_non_null(strstr(sum, "3 stimuli"));
    assert_non_null(strstr(sum, "unseen, not placed: 1, 2, 3"));
    assert_non_null(strstr(sum, "(82 in all)"));
    free(sum);
    responses_free(&rs);
    /* the embedding's ids are 0, 50, 84: a held-out "2" is no stimulus of it */
    const char *ids[] = {"0", "50", "84"};
    FILE *f = fopen(p, "w");
    fputs("head,near,far\n0,2,84\n", f);
    fclose(f);
    assert_int_equal(responses_read(p, RESP_AUTO, ids, 3, &rs, &err), -1);
    assert_non_null(strstr(err, "'2' is not in the id list"));
    free(err);
    unlink(p);
    free(p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(export_csv_filters_and_maps),
        cmocka_unit_test(plain_csv_formats),
        cmocka_unit_test(merl_json_votes),
        cmocka_unit_test(headerless_csv_needs_a_format),
        cmocka_unit_test(classic_headers_by_name),
        cmocka_unit_test(salmon_responses_csv),
        cmocka_unit_test(next_json_queries),
        cmocka_unit_test(unseen_stimuli_are_listed_not_placed),
        cmocka_unit_test(names_file),
        cmocka_unit_test(aggregate_merges_and_drops),
    };
    return cmocka_run_group_tests_name("responses_io", tests, NULL, NULL);
}
