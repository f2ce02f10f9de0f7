/* test_wire_images.c: the per-trial variant choice (training copies differ, a
 * validation repeat never reuses the original's bytes, re-fetches agree), the
 * variants themselves (distinct bytes, pixels within ±1 of the file), and the
 * per-key rate limiter. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "config.h"
#include "png_io.h"
#include "ratelimit.h"
#include "wire_images.h"

static void variants_follow_the_rules(void **state)
{
    (void)state;
    for (int K = 2; K <= 8; K++) {
        for (int64_t trial = 1; trial < 400; trial++) {
            int64_t salt = (int64_t)(trial * 7919 % 1000003);
            int train[3] = {5, 5, 9}, v[3], again[3];
            wire_trial_variants(K, salt, trial, train, 0, NULL, v);
            assert_int_not_equal(v[0], v[1]); /* two copies, two byte strings */
            for (int p = 0; p < 3; p++)
                assert_true(v[p] >= 0 && v[p] < K);
            wire_trial_variants(K, salt, trial, train, 0, NULL, again);
            assert_memory_equal(v, again, sizeof v); /* deterministic */
            int orig[3] = {1, 2, 3}, rep[3] = {3, 1, 2}, ov[3], rv[3];
            wire_trial_variants(K, salt, trial, orig, 0, NULL, ov);
            wire_trial_variants(K, salt, trial + 1000, rep, trial, orig, rv);
            assert_int_not_equal(rv[0], ov[2]); /* stimulus 3 */
            assert_int_not_equal(rv[1], ov[0]); /* stimulus 1 */
            assert_int_not_equal(rv[2], ov[1]); /* stimulus 2 */
        }
    }
    int v[3], s3[3] = {1, 2, 3};
    wire_trial_variants(1, 42, 7, s3, 0, NULL, v);
    assert_true(v[0] == 0 && v[1] == 0 && v[2] == 0);
    wire_trial_variants(0, 42, 7, s3, 0, NULL, v);
    assert_true(v[0] == 0 && v[1] == 0 && v[2] == 0);
}

static void variants_are_distinct_and_imperceptible(void **state)
{
    (void)state;
    char dir[] = "/tmp/triad_wire_XXXXXX";
    assert_non_null(mkdtemp(dir));
    char path[256], *err = NULL;
    Image *im = image_new(40, 30, 3);
    for (int i = 0; i < 40 * 30 * 3; i++)
        im->pixels[i] = (uint8_t)(i * 7 % 256);
    snprintf(path, sizeof path, "%s/a.png", dir);
    assert_int_equal(png_write(path, im, &err), 0);
    char sid[] = "a", simg[] = "a.png", sid2[] = "b", simg2[] = "b.png", path2[256];
    Image *im2 = image_new(40, 30, 3); /* a second stimulus, of another PNG size */
    for (int i = 0; i < 40 * 30 * 3; i++)
        im2->pixels[i] = (uint8_t)((i * 2654435761u) >> 24);
    snprintf(path2, sizeof path2, "%s/b.png", dir);
    assert_int_equal(png_write(path2, im2, &err), 0);
    ConfigStimulus st[2] = {{.id = sid, .image = simg}, {.id = sid2, .image = simg2}};
    Config cfg = {0};
    cfg.static_dir = dir;
    cfg.stimuli = st;
    cfg.n_stimuli = 2;
    cfg.protocol.image_variants = 4;
    cfg.protocol.image_padding = 1;
    cfg.sampling.seed = 3;
    WireImages *w = wire_images_load(&cfg, &err);
    assert_non_null(w);
    assert_int_equal(wire_images_variants(w), 4);
    const unsigned char *b[4];
    size_t len[4];
    for (int v = 0; v < 4; v++) {
        const char *type = NULL;
        b[v] = wire_images_get(w, 0, v, &len[v], &type);
        assert_non_null(b[v]);
        assert_string_equal(type, "image/png");
        for (int u = 0; u < v; u++)
            assert_false(len[u] == len[v] && !memcmp(b[u], b[v], len[v]));
        /* Decoded, every pixel is within 1 of the original, and some differ. */
        char vp[300];
        snprintf(vp, sizeof vp, "%s/v%d.png", dir, v);
        FILE *f = fopen(vp, "wb");
        assert_non_null(f);
        assert_int_equal(fwrite(b[v], 1, len[v], f), len[v]);
        fclose(f);
        Image *d = png_read(vp, 3, &err);
        assert_non_null(d);
        int changed = 0;
        for (int i = 0; i < 40 * 30 * 3; i++) {
            int diff = abs((int)d->pixels[i] - (int)im->pixels[i]);
            assert_true(diff <= 1);
            changed += diff;
        }
        assert_true(changed > 0 && changed < 40 * 30 / 16);
        image_free(d);
        unlink(vp);
    }
    for (int v = 1; v < 4; v++)
        assert_int_equal(len[v], len[0]); /* one size: Content-Length tells nothing */
    size_t len2 = 0;
    assert_non_null(wire_images_get(w, 1, 2, &len2, NULL));
    assert_int_equal(len2, len[0]);
    assert_null(wire_images_get(w, 0, 4, &len[0], NULL));
    wire_images_free(w);
    /* Without padding the sizes are the encoder's. */
    cfg.protocol.image_padding = 0;
    w = wire_images_load(&cfg, &err);
    assert_non_null(w);
    size_t l0 = 0, l1 = 0;
    assert_non_null(wire_images_get(w, 0, 0, &l0, NULL));
    assert_non_null(wire_images_get(w, 1, 0, &l1, NULL));
    assert_int_not_equal(l0, l1);
    assert_null(wire_images_get(w, 2, 0, &len[0], NULL));
    wire_images_free(w);
    cfg.n_stimuli = 1;
    /* K = 0: the file's own bytes. */
    cfg.protocol.image_variants = 0;
    w = wire_images_load(&cfg, &err);
    assert_non_null(w);
    assert_int_equal(wire_images_variants(w), 1);
    assert_non_null(wire_images_get(w, 0, 0, &len[0], NULL));
    wire_images_free(w);
    /* A 1x1 image cannot hold 4 distinct variants; a non-PNG none. */
    Image *one = image_new(1, 1, 1);
    assert_int_equal(png_write(path, one, &err), 0);
    cfg.protocol.image_variants = 4;
    assert_null(wire_images_load(&cfg, &err));
    assert_non_null(strstr(err, "too small"));
    free(err);
    err = NULL;
    FILE *f = fopen(path, "wb");
    fputs("not a png", f);
    fclose(f);
    assert_null(wire_images_load(&cfg, &err));
    assert_non_null(strstr(err, "not a PNG"));
    free(err);
    image_free(one);
    image_free(im);
    image_free(im2);
    unlink(path2);
    unlink(path);
    rmdir(dir);
}

static void rate_limits_per_key(void **state)
{
    (void)state;
    RateLimit *rl = ratelimit_new(3, 10000);
    int retry = 0, count = 0;
    for (int i = 0; i < 3; i++)
        assert_true(ratelimit_hit(rl, "1.2.3.4", 1000, &retry, &count));
    assert_int_equal(count, 3);
    assert_false(ratelimit_hit(rl, "1.2.3.4", 2000, &retry, NULL));
    assert_int_equal(retry, 9);
    assert_true(ratelimit_blocked(rl, "1.2.3.4", 2000, NULL));
    assert_true(ratelimit_hit(rl, "5.6.7.8", 2000, NULL, NULL)); /* others are not affected */
    ratelimit_refund(rl, "1.2.3.4");
    assert_false(ratelimit_blocked(rl, "1.2.3.4", 2000, NULL));
    assert_true(ratelimit_hit(rl, "1.2.3.4", 2000, NULL, NULL));
    assert_false(ratelimit_hit(rl, "1.2.3.4", 10999, NULL, NULL));
    assert_true(ratelimit_hit(rl, "1.2.3.4", 11000, NULL, &count)); /* a new window */
    assert_int_equal(count, 1);
    /* Bounded: a flood of keys evicts, never grows, and never fails. */
    char key[32];
    for (int i = 0; i < 200000; i++) {
        snprintf(key, sizeof key, "k%d", i);
        assert_true(ratelimit_hit(rl, key, 20000, NULL, NULL));
    }
    ratelimit_free(rl);
}

/* A flood of new keys never lifts a block: 16,500 addresses failing once
 * each (more than the table's 2^14 slots) leave a locked address locked. */
static void rate_limit_flood_keeps_locks(void **state)
{
    (void)state;
    RateLimit *rl = ratelimit_new(60, 600000);
    for (int i = 0; i < 60; i++)
        assert_true(ratelimit_hit(rl, "203.0.113.7", 1000, NULL, NULL));
    assert_true(ratelimit_blocked(rl, "203.0.113.7", 1000, NULL));
    char key[32];
    for (int i = 0; i < 16500; i++) {
        snprintf(key, sizeof key, "198.%d.%d.%d", i >> 16, (i >> 8) & 255, i & 255);
        assert_true(ratelimit_hit(rl, key, 2000 + i / 6, NULL, NULL));
    }
    int retry = 0;
    assert_true(ratelimit_blocked(rl, "203.0.113.7", 5000, &retry));
    assert_int_equal(retry, 596);
    ratelimit_free(rl);
    /* ... nor does a flood of keys that lock themselves: each stays, none is lost */
    RateLimit *two = ratelimit_new(1, 600000);
    for (int i = 0; i < 40000; i++) {
        snprintf(key, sizeof key, "k%d", i);
        assert_true(ratelimit_hit(two, key, 1000, NULL, NULL));
    }
    assert_true(ratelimit_blocked(two, "k0", 1001, NULL));
    ratelimit_free(two);
    RateLimit *off = ratelimit_new(0, 1000);
    for (int i = 0; i < 100; i++)
        assert_true(ratelimit_hit(off, "x", 0, NULL, NULL));
    assert_false(ratelimit_blocked(off, "x", 0, NULL));
    ratelimit_free(off);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(variants_follow_the_rules),
        cmocka_unit_test(variants_are_distinct_and_imperceptible),
        cmocka_unit_test(rate_limits_per_key),
        cmocka_unit_test(rate_limit_flood_keeps_locks),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
