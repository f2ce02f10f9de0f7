/* bench_study.h: the 39-stimulus study the store benchmarks open: placeholder
 * images, 10 training triplets and a config whose protocol and sampling
 * sections the caller gives. */
#ifndef TRIAD_BENCH_STUDY_H
#define TRIAD_BENCH_STUDY_H

#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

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

#endif
