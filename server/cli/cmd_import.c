/* cmd_import.c: `triad import CONFIG FILE [--format classic|salmon]
 * [--source NAME]`: adds standard triplet data (classic head,near,far CSV or
 * Salmon's responses CSV, see import.h) to an experiment's database, table
 * imported_triplets, for analysis with triad's tools (export imported.csv,
 * then `triad fit`). Importing the same source again adds nothing. The
 * server may be running: the insert is one short write transaction. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "config.h"
#include "paths.h"
#include "import.h"
#include "store.h"
#include "store_import.h"
#include "util.h"

static char *read_file(const char *path, char **errmsg)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    if (!f) {
        set_err(errmsg, "cannot open %s", path);
        return NULL;
    }
    size_t len = 0, cap = 0, n;
    char chunk[65536];
    while ((n = fread(chunk, 1, sizeof chunk, f)) > 0) {
        if (len + n + 1 > cap) {
            cap = 2 * (len + n + 1);
            char *p = realloc(buf, cap);
            if (!p) {
                free(buf);
                fclose(f);
                set_err(errmsg, "%s: out of memory", path);
                return NULL;
            }
            buf = p;
        }
        memcpy(buf + len, chunk, n);
        len += n;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        free(buf);
        set_err(errmsg, "cannot read %s", path);
        return NULL;
    }
    if (!buf)
        buf = calloc(1, 1);
    else
        buf[len] = '\0';
    if (buf && strlen(buf) != len) {
        free(buf);
        set_err(errmsg, "%s: not a text file (NUL byte)", path);
        return NULL;
    }
    return buf;
}

int cmd_import(int argc, char **argv)
{
    const char *cfg_path = NULL, *file = NULL, *format = "classic", *source = NULL;
    Config *cfg = NULL;
    Store *store = NULL;
    ImportRow *rows = NULL;
    const char **ids = NULL;
    char *text = NULL, *err = NULL;
    int n = 0, added = 0, ret = 1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--format") && i + 1 < argc)
            format = argv[++i];
        else if (!strcmp(argv[i], "--source") && i + 1 < argc)
            source = argv[++i];
        else if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            printf("usage: triad import CONFIG FILE [--format classic|salmon] [--source NAME]\n");
            return 0;
        } else if (argv[i][0] != '-' && !cfg_path)
            cfg_path = argv[i];
        else if (argv[i][0] != '-' && !file)
            file = argv[i];
        else {
            fprintf(stderr, "triad import: unexpected argument '%s'\n", argv[i]);
            return 2;
        }
    }
    int fmt = import_format_from_name(format);
    if (!cfg_path || !file || fmt < 0) {
        fprintf(stderr, "usage: triad import CONFIG FILE [--format classic|salmon] [--source NAME]\n");
        return 2;
    }
    if (!source) {
        const char *slash = strrchr(file, '/');
        source = slash ? slash + 1 : file;
    }
    const char *db[1];
    if (!(cfg = config_load(cfg_path, &err)) || !(db[0] = cfg->database) ||
        /* FILE is read as text; the database it goes into is written */
        paths_check_outputs((const char *const *)&file, 1, db, 1, "FILE", &err) < 0 || !(text = read_file(file, &err)))
        goto cleanup;
    ids = malloc((size_t)cfg->n_stimuli * sizeof *ids);
    if (!ids) {
        set_err(&err, "out of memory");
        goto cleanup;
    }
    for (int i = 0; i < cfg->n_stimuli; i++)
        ids[i] = cfg->stimuli[i].id;
    if (import_parse(text, (ImportFormat)fmt, ids, cfg->n_stimuli, &rows, &n, &err) < 0) {
        char *where = xasprintf("%s: %s", file, err);
        free(err);
        err = where;
        goto cleanup;
    }
    if (!(store = store_open(cfg->database, &err)) || store_bind_config(store, cfg, &err) < 0 ||
        store_import_rows(store, source, format, rows, n, &added, &err) < 0)
        goto cleanup;
    printf("imported %d of %d triplets from %s (source '%s') into %s\n", added, n, file, source,
           cfg->database);
    ret = 0;
cleanup:
    if (ret)
        fprintf(stderr, "triad import: %s\n", err ? err : "failed");
    free(err);
    free(text);
    free(ids);
    import_rows_free(rows, n);
    store_close(store);
    config_free(cfg);
    return ret;
}
