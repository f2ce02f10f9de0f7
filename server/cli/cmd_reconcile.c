/* cmd_reconcile.c: `triad reconcile CONFIG FILE [--platform mturk|prolific]
 * [--source NAME]`: imports a platform's own record of who submitted (an MTurk
 * batch results CSV or a Prolific submissions export, reconcile.h) and marks
 * every session confirmed or unmatched against all records imported so far.
 * The cleaned export limited to confirmed sessions is then
 * GET /api/v1/admin/export/responses.csv?confirmed=1. Prints a JSON summary.
 * The server may be running: it is one short write transaction. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "config.h"
#include "paths.h"
#include "reconcile.h"
#include "store_reconcile.h"
#include "util.h"

static char *slurp(const char *path, char **errmsg)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        set_err(errmsg, "cannot open %s", path);
        return NULL;
    }
    size_t len = 0, cap = 65536, got;
    char *buf = malloc(cap + 1);
    while (buf && (got = fread(buf + len, 1, cap - len, f)) > 0) {
        len += got;
        if (len == cap) {
            char *nb = cap < ((size_t)1 << 30) ? realloc(buf, 2 * cap + 1) : NULL;
            if (!nb) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = nb;
            cap *= 2;
        }
    }
    int bad = ferror(f);
    fclose(f);
    if (!buf || bad) {
        free(buf);
        set_err(errmsg, "cannot read %s", path);
        return NULL;
    }
    buf[len] = '\0';
    if (strlen(buf) != len) {
        free(buf);
        set_err(errmsg, "%s: not a text file (NUL byte)", path);
        return NULL;
    }
    return buf;
}

static int usage(FILE *out)
{
    fprintf(out, "usage: triad reconcile CONFIG FILE [--platform mturk|prolific] [--source NAME]\n"
                 "  FILE: an MTurk batch results CSV or a Prolific submissions export.\n"
                 "  Marks each session confirmed or unmatched; the confirmed sessions' cleaned\n"
                 "  data: GET /api/v1/admin/export/responses.csv?confirmed=1\n");
    return out == stdout ? 0 : 2;
}

int cmd_reconcile(int argc, char **argv)
{
    const char *cfg_path = NULL, *file = NULL, *source = NULL;
    Platform platform = PLATFORM_UNKNOWN;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--platform") && i + 1 < argc) {
            platform = platform_from_name(argv[++i]);
            if (platform == PLATFORM_UNKNOWN) {
                fprintf(stderr, "triad reconcile: --platform must be mturk or prolific\n");
                return 2;
            }
        } else if (!strcmp(argv[i], "--source") && i + 1 < argc) {
            source = argv[++i];
        } else if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            return usage(stdout);
        } else if (argv[i][0] != '-' && !cfg_path) {
            cfg_path = argv[i];
        } else if (argv[i][0] != '-' && !file) {
            file = argv[i];
        } else {
            fprintf(stderr, "triad reconcile: unexpected argument '%s'\n", argv[i]);
            return 2;
        }
    }
    if (!cfg_path || !file)
        return usage(stderr);
    if (!source) {
        const char *slash = strrchr(file, '/');
        source = slash ? slash + 1 : file;
    }
    int ret = 1, n = 0;
    char *err = NULL, *text = NULL;
    Config *cfg = NULL;
    Store *store = NULL;
    PlatformRecord *recs = NULL;
    json_t *summary = NULL;
    const char *db[1];
    if (!(cfg = config_load(cfg_path, &err)) || !(db[0] = cfg->database) ||
        /* FILE is read as text; the database it goes into is written */
        paths_check_outputs((const char *const *)&file, 1, db, 1, "FILE", &err) < 0 || !(text = slurp(file, &err)))
        goto cleanup;
    if (reconcile_parse(text, &platform, &recs, &n, &err) < 0) {
        char *where = xasprintf("%s: %s", file, err);
        free(err);
        err = where;
        goto cleanup;
    }
    if (!(store = store_open(cfg->database, &err)) || store_bind_config(store, cfg, &err) < 0 ||
        store_reconcile(store, platform, source, recs, n, now_ms(), &summary, &err) < 0)
        goto cleanup;
    char *txt = json_dumps(summary, JSON_INDENT(2));
    if (txt)
        printf("%s\n", txt);
    free(txt);
    ret = 0;
cleanup:
    if (ret)
        fprintf(stderr, "triad reconcile: %s\n", err ? err : "failed");
    free(err);
    free(text);
    platform_records_free(recs, n);
    json_decref(summary);
    store_close(store);
    config_free(cfg);
    return ret;
}
