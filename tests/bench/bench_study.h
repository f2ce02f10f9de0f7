/* bench_study.h: the 39-stimulus study the store benchmarks open: placeholder
 * images, 10 training triplets and a config whose protocol and sampling
 * sections the caller gives. */
#ifndef TRIAD_BENCH_STUDY_H
#define TRIAD_BENCH_STUDY_H

#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

#include "batch.h"
#include "config.h"
#include "store.h"

/* Makes dir (a mkdtemp template, changed in place) with static/s00..s38.png and
 * exp.json, whose "protocol" and "sampling" objects are the given JSON texts;
 * writes the config's path to path[size]. 0, or -1 after printing why. */
static int bench_study_write(char *dir, const char *protocol, const char *sampling, char *path,
                             size_t size)
{
    if (!mkdtemp(dir)) {
        perror("mkdtemp");
        return -1;
    }
    char p[256];
    snprintf(p, sizeof p, "%s/static", dir);
    mkdir(p, 0700);
    FILE *f;
    for (int i = 0; i < 39; i++) {
        snprintf(p, sizeof p, "%s/static/s%02d.png", dir, i);
        if (!(f = fopen(p, "w"))) {
            perror(p);
            return -1;
        }
        fputs("png", f);
        fclose(f);
    }
    snprintf(path, size, "%s/exp.json", dir);
    if (!(f = fopen(path, "w"))) {
        perror(path);
        return -1;
    }
    fprintf(f, "{\"database\": \"exp.db\", \"static_dir\": \"static\", \"stimuli\": [");
    for (int i = 0; i < 39; i++)
        fprintf(f, "%s{\"id\": \"s%02d\", \"image\": \"s%02d.png\"}", i ? ", " : "", i, i);
    fprintf(f, "], \"training\": [");
    for (int i = 0; i < 10; i++)
        fprintf(f, "%s{\"stimuli\": [\"s%02d\", \"s%02d\", \"s%02d\"], \"pair\": [0, 1]}", i ? ", " : "",
                i, i, i + 1);
    fprintf(f, "], \"protocol\": %s, \"sampling\": %s}\n", protocol, sampling);
    fclose(f);
    return 0;
}

/* bench_study_write, then the study's config, store and first batch: 0, or
 * -1 after printing why (after name). */
static int bench_study_open(const char *name, char *dir, const char *protocol, const char *sampling,
                            Config **cfg, Store **s)
{
    char p[256], *err = NULL;
    *s = NULL;
    if (bench_study_write(dir, protocol, sampling, p, sizeof p) < 0)
        return -1;
    *cfg = config_load(p, &err);
    *s = *cfg ? store_open((*cfg)->database, &err) : NULL;
    if (!*s || store_bind_config(*s, *cfg, &err) < 0 || batch_ensure_first(*s, *cfg, &err) < 0) {
        fprintf(stderr, "%s: %s\n", name, err);
        free(err);
        return -1;
    }
    return 0;
}

/* Closes what bench_study_open opened and removes dir: the exit status. */
static int bench_study_close(const char *dir, Config *cfg, Store *s)
{
    char p[256];
    store_close(s);
    config_free(cfg);
    snprintf(p, sizeof p, "rm -rf '%s'", dir);
    return system(p) == 0 ? 0 : 1;
}

#endif
