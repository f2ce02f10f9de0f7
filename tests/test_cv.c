/* test_cv.c: λ cross-validation (Fig. 3), its JSON/PNG outputs, the plot
 * module, and the embedding helpers (Eq. 9, majority agreement). */
#define _GNU_SOURCE 1 /* memmem */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <unistd.h>
#include <cmocka.h>
#include <jansson.h>

#include "cv.h"
#include "embedding.h"
#include "plot.h"
#include "png_io.h"
#include "synth.h"

static void embedding_of_known_gram(void **state)
{
    (void)state;
    /* three points on a line at -1, 0, 1: K = x xᵀ, one eigenvalue 2 */
    double K[9] = {1, 0, -1, 0, 0, 0, -1, 0, 1};
    Embedding e;
    assert_int_equal(embedding_from_gram(3, K, 0, 0.99, &e, NULL), 0);
    assert_int_equal(e.d, 1);
    assert_true(fabs(e.eigenvalues[0] - 2) < 1e-12 && fabs(e.explained[0] - 1) < 1e-12);
    assert_true(fabs(fabs(e.X[0]) - 1) < 1e-12 && fabs(e.X[1]) < 1e-12);
    assert_true(fabs(e.X[0] + e.X[2]) < 1e-12);
    embedding_free(&e);
    assert_int_equal(embedding_from_gram(3, K, 2, 0.99, &e, NULL), 0);
    assert_int_equal(e.d, 2);
    embedding_free(&e);
    double ex[4] = {0.6, 0.3, 0.095, 0.005};
    assert_int_equal(embedding_choose_dimension(ex, 4, 0.99), 3);
    assert_int_equal(embedding_choose_dimension(ex, 4, 0.5), 1);
}

static void majority_counts_ties_and_answers(void **state)
{
    (void)state;
    double X[4] = {0, 1, 3, 10}; /* 1-D points 0..3 */
    Triplet t[] = {
        {0, 1, 2, TRIPLET_ODD, 2}, {1, 2, 0, TRIPLET_ODD, 1},  /* majority (0,1): agrees */
        {1, 2, 3, TRIPLET_ODD, 1}, {3, 2, 1, TRIPLET_ODD, 1},  /* tie: not scored */
        {3, 0, 1, TRIPLET_CLASSIC, 3},                         /* head 3 nearer 0: wrong */
        {1, 0, 2, TRIPLET_CLASSIC, 1},                         /* head 1 nearer 0: right */
    };
    MajorityResult r;
    assert_int_equal(majority_agreement(4, 1, X, t, 6, &r, NULL), 0);
    assert_int_equal(r.triplets, 4);
    assert_int_equal(r.ties, 1);
    assert_int_equal(r.agree, 2);
    assert_true(fabs(r.agreement - 2.0 / 3) < 1e-12);
    Triplet bad = {0, 1, 9, TRIPLET_ODD, 1};
    char *err = NULL;
    assert_int_equal(majority_agreement(4, 1, X, &bad, 1, &r, &err), -1);
    free(err);
}

static Triplet *instance(size_t *m, int *n)
{
    *n = 12;
    double X[12 * 2];
    Triplet *t = malloc(150 * 4 * sizeof(Triplet));
    *m = synth_responses(3, *n, 2, 150, 4, 0.15, X, t);
    return t;
}

static void cv_curves_are_sane_and_deterministic(void **state)
{
    (void)state;
    int n;
    size_t m;
    Triplet *t = instance(&m, &n);
    double grid[] = {0.25, 1, 4, 16, 64};
    CvSettings s = cv_default_settings();
    s.lambdas = grid;
    s.nlambda = 5;
    s.repeats = 3;
    CvResult a, b;
    char *err = NULL;
    assert_int_equal(cv_run(n, t, m, &s, &a, &err), 0);
    assert_int_equal(a.nlambda, 5);
    assert_int_equal(a.solves, 15);
    assert_int_equal(a.unsolved, 0);
    for (int l = 0; l < 5; l++) {
        assert_true(a.lambda[l] == grid[l]);
        /* errors are fractions */
        assert_true(a.train_mean[l] >= 0 && a.train_mean[l] <= 1);
        assert_true(a.val_mean[l] >= 0 && a.val_mean[l] <= 1);
        assert_true(a.train_sd[l] >= 0 && a.val_sd[l] >= 0);
        assert_true(a.val_mean[a.argmin] <= a.val_mean[l]);
        assert_true(a.rank_mean[l] >= 1);
        assert_int_equal(a.uncertified[l], 0);
        assert_int_equal(a.local[l], 0);
    }
    /* the default one-standard-error rule: the largest λ within one standard
     * error of the minimum, never a smaller λ than the argmin */
    assert_int_equal(a.rule, CV_RULE_ONE_SE);
    assert_true(fabs(a.threshold - (a.val_mean[a.argmin] + a.val_sd[a.argmin] / sqrt(3.0))) < 1e-12);
    assert_true(a.best >= a.argmin);
    assert_true(a.val_mean[a.best] <= a.threshold + 1e-12);
    for (int l = a.best + 1; l < 5; l++)
        assert_true(a.val_mean[l] > a.threshold);
    assert_int_equal(a.at_edge, a.best == 4 || a.argmin == 4 ? 1 : a.argmin == 0 ? -1 : 0);
    /* λ trades violations for rank: large λ fits worse and has lower rank */
    assert_true(a.train_mean[0] <= a.train_mean[4]);
    assert_true(a.rank_mean[0] >= a.rank_mean[4]);
    /* the planted 2-D structure is learnt: held-out error well below chance */
    assert_true(a.val_mean[a.best] < 0.25);
    assert_true(a.best_lambda == grid[a.best]);
    /* same seed, two threads: the same numbers */
    s.threads = 2;
    assert_int_equal(cv_run(n, t, m, &s, &b, &err), 0);
    for (int l = 0; l < 5; l++)
        assert_true(fabs(a.val_mean[l] - b.val_mean[l]) < 1e-9);
    cv_result_free(&b);
    /* the argmin rule, as an option */
    s.rule = CV_RULE_MIN;
    assert_int_equal(cv_run(n, t, m, &s, &b, &err), 0);
    assert_int_equal(b.best, a.argmin);
    assert_int_equal(b.rule, CV_RULE_MIN);
    cv_result_free(&b);
    /* λ = 0 solves are counted apart: no certificate, but no limit hit either */
    double g0[] = {0, 4};
    s.lambdas = g0;
    s.nlambda = 2;
    s.rule = CV_RULE_ONE_SE;
    assert_int_equal(cv_run(n, t, m, &s, &b, &err), 0);
    assert_int_equal(b.local[0] + b.uncertified[0], 3);
    assert_int_equal(b.local[1], 0);
    assert_int_not_equal(b.at_edge, 0); /* two λ: any choice is at an edge */
    cv_result_free(&b);
    s.lambdas = grid;
    s.nlambda = 5;
    /* outputs */
    char js[] = "/tmp/triad-test-cv-XXXXXX";
    int fd = mkstemp(js);
    close(fd);
    char png[64];
    snprintf(png, sizeof png, "%s.png", js);
    assert_int_equal(cv_write_json(&a, js, &err), 0);
    json_t *root = json_load_file(js, 0, NULL);
    assert_non_null(root);
    assert_int_equal(json_array_size(json_object_get(root, "validation_error_mean")), 5);
    assert_true(json_real_value(json_object_get(root, "best_lambda")) == a.best_lambda);
    assert_string_equal(json_string_value(json_object_get(root, "rule")), "one_se");
    assert_non_null(strstr(json_string_value(json_object_get(root, "error_unit")), "fraction"));
    assert_int_equal(json_array_size(json_object_get(root, "uncertified")), 5);
    json_decref(root);
    assert_int_equal(cv_write_png(&a, png, &err), 0);
    Image *img = png_read(png, 3, &err);
    assert_non_null(img);
    assert_int_equal(img->width, 1800); /* 6 in at 300 dpi */
    image_free(img);
    unlink(js);
    unlink(png);
    cv_result_free(&a);
    cv_result_free(NULL);
    free(t);
}

static void cv_refuses_bad_input(void **state)
{
    (void)state;
    Triplet t[2] = {{0, 1, 2, TRIPLET_ODD, 1}, {0, 1, 3, TRIPLET_ODD, 1}};
    CvSettings s = cv_default_settings();
    CvResult r;
    char *err = NULL;
    assert_int_equal(cv_run(4, t, 2, &s, &r, &err), -1);
    assert_non_null(strstr(err, "too few"));
    free(err);
    err = NULL;
    s.holdout = 1.5;
    assert_int_equal(cv_run(4, t, 2, &s, &r, &err), -1);
    free(err);
    err = NULL;
    s = cv_default_settings();
    t[1].k = 7;
    assert_int_equal(cv_run(4, t, 2, &s, &r, &err), -1);
    assert_non_null(strstr(err, "outside"));
    free(err);
}

/* The figures are real PNG / SVG / PDF with text in a real font. */
static void plot_writes_png_svg_pdf(void **state)
{
    (void)state;
    double x[3] = {0, 1, 2}, y[3] = {0.1, 0.3, 0.2}, e[3] = {0.02, 0.05, 0.01};
    unsigned char fl[3] = {0, 1, 0};
    PlotSeries s = {x, y, e, fl, 3, {200, 0, 0}, "validation", 1, 0};
    PlotPanel p = plot_default_panel();
    p.title = "Title";
    p.xlabel = "λ";
    p.ylabel = "error";
    p.y_percent = 1;
    p.vline = 1;
    p.vline_label = "λ = 1";
    p.series = &s;
    p.nseries = 1;
    PlotPage pg = plot_default_page();
    unsigned char *buf = NULL;
    size_t len = 0;
    char *err = NULL;
    assert_int_equal(plot_render(PLOT_PNG, &pg, &p, 1, &buf, &len, &err), 0);
    assert_true(len > 1000 && !memcmp(buf + 1, "PNG", 3));
    /* print resolution: 6 x 4 in at 300 dpi */
    assert_int_equal((buf[16] << 24) | (buf[17] << 16) | (buf[18] << 8) | buf[19], 1800);
    assert_int_equal((buf[20] << 24) | (buf[21] << 16) | (buf[22] << 8) | buf[23], 1200);
    free(buf);
    assert_int_equal(plot_render(PLOT_SVG, &pg, &p, 1, &buf, &len, &err), 0);
    assert_non_null(memmem(buf, len, "<svg", 4));
    assert_non_null(memmem(buf, len, "glyph", 5)); /* text as font glyphs, not pixels */
    free(buf);
    assert_int_equal(plot_render(PLOT_PDF, &pg, &p, 1, &buf, &len, &err), 0);
    assert_true(!memcmp(buf, "%PDF", 4));
    assert_non_null(memmem(buf, len, "DejaVu", 6)); /* the font is embedded */
    free(buf);
    /* two panels, a scatter */
    PlotPanel two[2] = {p, p};
    assert_int_equal(plot_render(PLOT_PNG, &pg, two, 2, &buf, &len, &err), 0);
    free(buf);
    const char *labels[3] = {"a", "b", "c"};
    const char *images[3] = {NULL, "/nonexistent.png", NULL};
    PlotScatter sc = {x, y, 3, labels, images, 0, "Embedding", "dimension 1", "dimension 2", NULL};
    int missing = 0;
    assert_int_equal(plot_scatter_render(PLOT_SVG, &pg, &sc, &buf, &len, &missing, &err), 0);
    assert_int_equal(missing, 1);
    free(buf);
    /* errors */
    pg.width_pt = 10;
    assert_int_equal(plot_render(PLOT_PNG, &pg, &p, 1, &buf, &len, &err), -1);
    assert_non_null(strstr(err, "out of range"));
    free(err);
    err = NULL;
    pg = plot_default_page();
    double nanv[1] = {NAN};
    PlotSeries none = {nanv, nanv, NULL, NULL, 1, {0, 0, 0}, NULL, 0, 0};
    p.series = &none;
    assert_int_equal(plot_render(PLOT_PNG, &pg, &p, 1, &buf, &len, &err), -1);
    assert_non_null(strstr(err, "no finite points"));
    free(err);
    assert_int_equal(plot_format_parse("fig.PDF"), PLOT_PDF);
    assert_int_equal(plot_format_parse("fig.jpg"), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(embedding_of_known_gram),
        cmocka_unit_test(majority_counts_ties_and_answers),
        cmocka_unit_test(cv_curves_are_sane_and_deterministic),
        cmocka_unit_test(cv_refuses_bad_input),
        cmocka_unit_test(plot_writes_png_svg_pdf),
    };
    return cmocka_run_group_tests_name("cv", tests, NULL, NULL);
}
