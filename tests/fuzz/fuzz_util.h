/* fuzz_util.h: small helpers shared by the libFuzzer harnesses: a private
 * temporary folder per process and writing an input to a file in it. */
#ifndef TRIAD_FUZZ_UTIL_H
#define TRIAD_FUZZ_UTIL_H
#ifndef _XOPEN_SOURCE
#define _XOPEN_SOURCE 700 /* nftw */
#endif
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <ftw.h>
#include <unistd.h>

__attribute__((unused)) static int rm_entry(const char *p, const struct stat *st, int flag, struct FTW *ftw)
{
    (void)st;
    (void)flag;
    (void)ftw;
    remove(p);
    return 0;
}

static char fuzz_dir[64];
__attribute__((unused)) static void fuzz_rmdir(void) { nftw(fuzz_dir, rm_entry, 16, FTW_DEPTH | FTW_PHYS); }

/* Creates (once) a temporary folder, removed at exit; returns its path. */
__attribute__((unused)) static const char *fuzz_tmpdir(void)
{
    char *dir = fuzz_dir;
    if (!dir[0]) {
        snprintf(dir, sizeof fuzz_dir, "/tmp/triad-fuzz-XXXXXX");
        if (!mkdtemp(dir)) {
            perror("mkdtemp");
            abort();
        }
        atexit(fuzz_rmdir);
    }
    return dir;
}

/* Writes len bytes to path (truncating); aborts on failure (not the input's fault). */
__attribute__((unused)) static void fuzz_write(const char *path, const void *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    if (!f || (len && fwrite(data, 1, len, f) != len) || fclose(f) != 0) {
        perror(path);
        abort();
    }
}

/* A NUL-terminated copy of the input (caller frees). */
__attribute__((unused)) static char *fuzz_cstr(const uint8_t *data, size_t len)
{
    char *s = malloc(len + 1);
    if (!s)
        abort();
    memcpy(s, data, len);
    s[len] = '\0';
    return s;
}

/* Checks a property of the code under test: abort (a crash for libFuzzer) when false. */
#define FUZZ_CHECK(cond)                                                                      \
    do {                                                                                       \
        if (!(cond)) {                                                                         \
            fprintf(stderr, "%s:%d: FUZZ_CHECK failed: %s\n", __FILE__, __LINE__, #cond);      \
            abort();                                                                           \
        }                                                                                      \
    } while (0)

#endif
