/* test_stimuli.c: achromatic conversion (paper §4), config JSON, and the
 * `triad stimuli` command, on images this test writes itself. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>
#include <jansson.h>

#include "commands.h"
#include "png_io.h"
#include "stimuli.h"

typedef struct {
    char dir[64];
} Fixture;

static char *path_in(const Fixture *fx, const char *name)
{
    size_t len = strlen(fx->dir) + strlen(name) + 2;
    char *p = malloc(len);
    assert_non_null(p);
    snprintf(p, len, "%s/%s", fx->dir, name);
    return p;
}

/* A w x h image with channels c whose pixel p has R=3p, G=3p+1, B=3p+5
 * (mod 256), so the mean 3p+2 is exact and the rounding case is covered
 * by the +1/+5 offsets: (3p + 3p+1 + 3p+5 + 1) / 3 = 3p + 2. */
static void write_pattern(const char *path, int w, int h, int c)
{
    Image *img = image_new(w, h, c);
    assert_non_null(img);
    for (int p = 0; p < w * h; p++) {
        uint8_t *px = img->pixels + p * c;
        px[0] = (uint8_t)(3 * p % 240);
        px[1] = (uint8_t)(3 * p % 240 + 1);
        px[2] = (uint8_t)(3 * p % 240 + 5);
        if (c == 4)
            px[3] = 255;
    }
    char *err = NULL;
    assert_int_equal(png_write(path, img, &err), 0);
    image_free(img);
}

static void check_gray_pattern(const char *path, int w, int h)
{
    char *err = NULL;
    Image *g = png_read(path, 1, &err);
    assert_non_null(g);
    assert_int_equal(g->width, w);
    assert_int_equal(g->height, h);
    for (int p = 0; p < w * h; p++)
        assert_int_equal(g->pixels[p], 3 * p % 240 + 2);
    image_free(g);
}

static int setup(void **state)
{
    Fixture *fx = calloc(1, sizeof *fx);
    if (!fx)
        return -1;
    strcpy(fx->dir, "/tmp/triad_stimuli_XXXXXX");
    if (!mkdtemp(fx->dir))
        return -1;
    *state = fx;
    return 0;
}

static int teardown(void **state)
{
    Fixture *fx = *state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", fx->dir);
    int rc = system(cmd);
    free(fx);
    return rc == 0 ? 0 : -1;
}

static void converts_rgb_to_mean_gray(void **state)
{
    Fixture *fx = *state;
    char *src = path_in(fx, "a.png"), *dst = path_in(fx, "a-gray.png");
    write_pattern(src, 7, 5, 3);
    char *err = NULL;
    int w = 0, h = 0;
    assert_int_equal(stimuli_convert_file(src, dst, &w, &h, &err), 0);
    assert_null(err);
    assert_int_equal(w, 7);
    assert_int_equal(h, 5);
    check_gray_pattern(dst, 7, 5);

    /* The output really is a 1-channel PNG: colour type byte 0 (gray) in IHDR. */
    FILE *f = fopen(dst, "rb");
    assert_non_null(f);
    unsigned char head[26];
    assert_int_equal(fread(head, 1, sizeof head, f), sizeof head);
    fclose(f);
    assert_int_equal(head[24], 8); /* bit depth */
    assert_int_equal(head[25], 0); /* colour type gray */
    free(src);
    free(dst);
}

static void converts_rgba_and_gray_sources(void **state)
{
    Fixture *fx = *state;
    char *src = path_in(fx, "b.png"), *dst = path_in(fx, "b-gray.png");
    char *dst2 = path_in(fx, "b-gray2.png");
    write_pattern(src, 4, 6, 4);
    char *err = NULL;
    assert_int_equal(stimuli_convert_file(src, dst, NULL, NULL, &err), 0);
    check_gray_pattern(dst, 4, 6);
    /* Converting an already gray image leaves it unchanged. */
    assert_int_equal(stimuli_convert_file(dst, dst2, NULL, NULL, &err), 0);
    check_gray_pattern(dst2, 4, 6);
    free(src);
    free(dst);
    free(dst2);
}

static void conversion_errors_name_the_file(void **state)
{
    Fixture *fx = *state;
    char *missing = path_in(fx, "missing.png"), *dst = path_in(fx, "out.png");
    char *err = NULL;
    assert_int_equal(stimuli_convert_file(missing, dst, NULL, NULL, &err), -1);
    assert_non_null(err);
    assert_non_null(strstr(err, missing));
    free(err);
    err = NULL;

    char *notpng = path_in(fx, "text.png");
    FILE *f = fopen(notpng, "w");
    assert_non_null(f);
    fputs("not a png\n", f);
    fclose(f);
    assert_int_equal(stimuli_convert_file(notpng, dst, NULL, NULL, &err), -1);
    assert_non_null(err);
    free(err);
    err = NULL;

    /* Converting a file onto itself would destroy the source. */
    char *src = path_in(fx, "c.png");
    write_pattern(src, 2, 2, 3);
    assert_int_equal(stimuli_convert_file(src, src, NULL, NULL, &err), -1);
    assert_non_null(err);
    free(err);
    err = NULL;

    char *baddst = path_in(fx, "no/such/dir.png");
    assert_int_equal(stimuli_convert_file(src, baddst, NULL, NULL, &err), -1);
    assert_non_null(err);
    assert_non_null(strstr(err, baddst));
    free(err);
    assert_int_equal(access(dst, F_OK), -1); /* nothing written on failure */
    free(missing);
    free(dst);
    free(notpng);
    free(src);
    free(baddst);
}

static void ids_are_checked(void **state)
{
    (void)state;
    assert_true(stimuli_valid_id("alum-bronze"));
    assert_true(stimuli_valid_id("two_layer.gold2"));
    assert_false(stimuli_valid_id(""));
    assert_false(stimuli_valid_id(".hidden"));
    assert_false(stimuli_valid_id("../etc"));
    assert_false(stimuli_valid_id("a b"));
    assert_false(stimuli_valid_id("a/b"));
    char longid[70];
    memset(longid, 'x', 65);
    longid[65] = '\0';
    assert_false(stimuli_valid_id(longid));
    longid[64] = '\0';
    assert_true(stimuli_valid_id(longid));
}

static void config_json_lists_ids_and_images(void **state)
{
    (void)state;
    const char *ids[] = {"chrome", "brass"};
    char *text = stimuli_config_json(ids, 2, "stimuli/merl-metals");
    assert_non_null(text);
    assert_int_equal(text[strlen(text) - 1], '\n');
    json_error_t jerr;
    json_t *arr = json_loads(text, 0, &jerr);
    assert_non_null(arr);
    assert_int_equal(json_array_size(arr), 2);
    assert_string_equal(json_string_value(json_object_get(json_array_get(arr, 1), "id")), "brass");
    assert_string_equal(json_string_value(json_object_get(json_array_get(arr, 1), "image")),
                        "stimuli/merl-metals/brass.png");
    json_decref(arr);
    free(text);

    text = stimuli_config_json(ids, 1, "");
    arr = json_loads(text, 0, &jerr);
    assert_string_equal(json_string_value(json_object_get(json_array_get(arr, 0), "image")),
                        "chrome.png");
    json_decref(arr);
    free(text);
}

/* Runs `triad stimuli` with args[0..argc-1] (copied, as main's argv would
 * be writable), stdout captured into *out (caller frees). */
static int run_cmd(const Fixture *fx, char **out, int argc, const char *const *args)
{
    char *argv[16];
    assert_true(argc < 16);
    for (int i = 0; i < argc; i++)
        assert_non_null(argv[i] = strdup(args[i]));
    char *cap = path_in(fx, "stdout.txt");
    fflush(stdout);
    int saved = dup(1);
    assert_true(saved >= 0);
    FILE *f = fopen(cap, "w");
    assert_non_null(f);
    assert_true(dup2(fileno(f), 1) >= 0);
    int status = cmd_stimuli(argc, argv);
    for (int i = 0; i < argc; i++)
        free(argv[i]);
    fflush(stdout);
    assert_true(dup2(saved, 1) >= 0);
    close(saved);
    fclose(f);
    f = fopen(cap, "r");
    assert_non_null(f);
    char *buf = calloc(1, 8192);
    assert_non_null(buf);
    size_t got = fread(buf, 1, 8191, f);
    buf[got] = '\0';
    fclose(f);
    free(cap);
    if (out)
        *out = buf;
    else
        free(buf);
    return status;
}

static void command_converts_named_and_listed(void **state)
{
    Fixture *fx = *state;
    char *src = path_in(fx, "src"), *dst = path_in(fx, "dst"), *dst2 = path_in(fx, "dst2");
    char cmd[256];
    snprintf(cmd, sizeof cmd, "mkdir -p '%s'", src);
    assert_int_equal(system(cmd), 0);
    char *p = path_in(fx, "src/one.png");
    write_pattern(p, 3, 3, 3);
    free(p);
    p = path_in(fx, "src/two.png");
    write_pattern(p, 3, 3, 3);
    free(p);

    /* Names on the command line, ".png" optional, JSON on stdout. */
    char *out = NULL;
    const char *argv1[] = {"stimuli", src, dst, "--json", "stimuli/set", "one", "two.png"};
    assert_int_equal(run_cmd(fx, &out, 7, argv1), 0);
    json_error_t jerr;
    json_t *arr = json_loads(out, 0, &jerr);
    assert_non_null(arr);
    assert_int_equal(json_array_size(arr), 2);
    assert_string_equal(json_string_value(json_object_get(json_array_get(arr, 1), "id")), "two");
    assert_string_equal(json_string_value(json_object_get(json_array_get(arr, 1), "image")),
                        "stimuli/set/two.png");
    json_decref(arr);
    free(out);
    p = path_in(fx, "dst/one.png");
    check_gray_pattern(p, 3, 3);
    free(p);
    p = path_in(fx, "dst/two.png");
    check_gray_pattern(p, 3, 3);
    free(p);

    /* A list file with comments and blank lines; no --json, no stdout. */
    char *list = path_in(fx, "names.txt");
    FILE *f = fopen(list, "w");
    assert_non_null(f);
    fputs("# metals\n\n  two  # trailing comment\r\n", f);
    fclose(f);
    const char *argv2[] = {"stimuli", src, dst2, "--list", list};
    assert_int_equal(run_cmd(fx, &out, 5, argv2), 0);
    assert_string_equal(out, "");
    free(out);
    p = path_in(fx, "dst2/two.png");
    check_gray_pattern(p, 3, 3);
    free(p);
    p = path_in(fx, "dst2/one.png");
    assert_int_equal(access(p, F_OK), -1);
    free(p);
    free(list);
    free(src);
    free(dst);
    free(dst2);
}

static void command_refuses_bad_input(void **state)
{
    Fixture *fx = *state;
    char *src = path_in(fx, "src"), *dst = path_in(fx, "dst3");
    char cmd[256];
    snprintf(cmd, sizeof cmd, "mkdir -p '%s'", src);
    assert_int_equal(system(cmd), 0);
    char *p = path_in(fx, "src/one.png");
    write_pattern(p, 2, 2, 3);
    free(p);

    const char *no_names[] = {"stimuli", src, dst};
    assert_int_equal(run_cmd(fx, NULL, 3, no_names), 2);
    const char *unknown[] = {"stimuli", src, dst, "--bogus", "one"};
    assert_int_equal(run_cmd(fx, NULL, 5, unknown), 2);
    const char *both[] = {"stimuli", src, dst, "--list", "x", "one"};
    assert_int_equal(run_cmd(fx, NULL, 6, both), 2);
    const char *twice[] = {"stimuli", src, dst, "one", "one.png"};
    assert_int_equal(run_cmd(fx, NULL, 5, twice), 1);
    const char *escape[] = {"stimuli", src, dst, "../one"};
    assert_int_equal(run_cmd(fx, NULL, 4, escape), 1);
    const char *missing[] = {"stimuli", src, dst, "one", "absent"};
    assert_int_equal(run_cmd(fx, NULL, 5, missing), 1);
    const char *nolist[] = {"stimuli", src, dst, "--list", "/nonexistent/list.txt"};
    assert_int_equal(run_cmd(fx, NULL, 5, nolist), 1);
    free(src);
    free(dst);
}

/* --color keeps RGB; fitting averages areas and keeps the aspect;
 * the 2x copy exists only when the source is large enough. */
static void prepare_colour_fit_and_2x(void **state)
{
    Fixture *fx = *state;
    char src[256], dst[256], dst2[256];
    snprintf(src, sizeof src, "%s/big.png", fx->dir);
    Image *img = image_new(80, 40, 3);
    assert_non_null(img);
    for (int y = 0; y < 40; y++)
        for (int x = 0; x < 80; x++) { /* left half red, right half blue */
            uint8_t *px = img->pixels + ((size_t)y * 80 + x) * 3;
            px[0] = x < 40 ? 200 : 0;
            px[2] = x < 40 ? 0 : 100;
        }
    char *err = NULL;
    assert_int_equal(png_write(src, img, &err), 0);
    image_free(img);
    snprintf(dst, sizeof dst, "%s/fit.png", fx->dir);
    snprintf(dst2, sizeof dst2, "%s/fit@2x.png", fx->dir);
    StimuliOptions opt = {1, 20};
    int w = 0, h = 0, two = -1;
    assert_int_equal(stimuli_prepare(src, dst, dst2, &opt, &w, &h, &two, &err), 0);
    assert_int_equal(w, 20); /* 80 x 40 fitted into 20 x 20 */
    assert_int_equal(h, 10);
    assert_int_equal(two, 1); /* 80 x 40 >= 2 x 20 in width, and 40 >= 40 */
    Image *out = png_read(dst, 3, &err);
    assert_non_null(out);
    assert_int_equal(out->pixels[0], 200); /* colour kept */
    assert_int_equal(out->pixels[2], 0);
    assert_int_equal(out->pixels[(size_t)(19) * 3 + 2], 100);
    image_free(out);
    out = png_read(dst2, 1, &err);
    assert_non_null(out);
    assert_int_equal(out->width, 40);
    image_free(out);
    /* Grey, and too small for a 2x copy. */
    opt = (StimuliOptions){0, 30};
    remove(dst2);
    assert_int_equal(stimuli_prepare(src, dst, dst2, &opt, &w, &h, &two, &err), 0);
    assert_int_equal(two, 0);
    assert_int_equal(w, 30);
    assert_int_equal(h, 15);
    assert_int_equal(access(dst2, F_OK), -1);
    out = png_read(dst, 3, &err);
    assert_int_equal(out->pixels[0], 67); /* mean of (200, 0, 0) */
    assert_int_equal(out->pixels[1], 67);
    image_free(out);
    /* A small image is never enlarged. */
    Image *small = image_new(5, 5, 1);
    Image *same = stimuli_fit(small, 298, 298);
    assert_int_equal(same->width, 5);
    image_free(small);
    image_free(same);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(converts_rgb_to_mean_gray),
        cmocka_unit_test(converts_rgba_and_gray_sources),
        cmocka_unit_test(conversion_errors_name_the_file),
        cmocka_unit_test(ids_are_checked),
        cmocka_unit_test(config_json_lists_ids_and_images),
        cmocka_unit_test(command_converts_named_and_listed),
        cmocka_unit_test(command_refuses_bad_input),
        cmocka_unit_test(prepare_colour_fit_and_2x),
    };
    return cmocka_run_group_tests_name("stimuli", tests, setup, teardown);
}
