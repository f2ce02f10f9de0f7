/* test_png_io.c: PNG round trip, gray conversion, and read errors. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "png_io.h"

static void round_trip_rgb_then_gray(void **state)
{
    (void)state;
    Image *img = image_new(5, 3, 3);
    assert_non_null(img);
    for (int p = 0; p < 15; p++) {
        img->pixels[3 * p + 0] = (uint8_t)(10 * p);
        img->pixels[3 * p + 1] = (uint8_t)(10 * p + 3);
        img->pixels[3 * p + 2] = (uint8_t)(10 * p + 6);
    }
    char path[] = "/tmp/triad_png_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    char *err = NULL;
    assert_int_equal(png_write(path, img, &err), 0);
    Image *back = png_read(path, 3, &err);
    assert_non_null(back);
    assert_int_equal(back->width, 5);
    assert_int_equal(back->height, 3);
    assert_memory_equal(back->pixels, img->pixels, 45);
    Image *gray = image_to_gray_mean(back);
    assert_non_null(gray);
    for (int p = 0; p < 15; p++)
        assert_int_equal(gray->pixels[p], 10 * p + 3); /* mean of R, G, B */
    unlink(path);
    image_free(img);
    image_free(back);
    image_free(gray);
}

static void missing_file_is_an_error(void **state)
{
    (void)state;
    char *err = NULL;
    assert_null(png_read("/nonexistent/x.png", 1, &err));
    assert_non_null(err);
    assert_non_null(strstr(err, "/nonexistent/x.png"));
    free(err);
}

static void bad_sizes_are_refused(void **state)
{
    (void)state;
    assert_null(image_new(0, 3, 1));
    assert_null(image_new(3, 3, 2));
    image_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(round_trip_rgb_then_gray),
        cmocka_unit_test(missing_file_is_an_error),
        cmocka_unit_test(bad_sizes_are_refused),
    };
    return cmocka_run_group_tests_name("png_io", tests, NULL, NULL);
}
