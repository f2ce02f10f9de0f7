/* cmd_stimuli.c: `triad stimuli`, turning renders into achromatic stimuli.
 *
 *   triad stimuli SRC_DIR DST_DIR [--color] [--json PREFIX] (--list FILE | NAME...)
 *
 * For each NAME, reads SRC_DIR/NAME.png and writes DST_DIR/NAME.png as the
 * mean of R, G and B (paper §4, "Stimuli"). With --json, prints the config's
 * `stimuli` array to stdout, images at PREFIX/NAME.png under static_dir.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "commands.h"
#include "log.h"
#include "paths.h"
#include "stimuli.h"

#define MAX_STIMULI 4096

static const char usage_text[] =
    "usage: triad stimuli SRC_DIR DST_DIR [--color] [--json PREFIX] (--list FILE | NAME...)\n"
    "  Converts SRC_DIR/NAME.png to the achromatic DST_DIR/NAME.png (mean of R, G, B).\n"
    "  --color        keep the colour (an 8-bit RGB PNG) instead\n"
    "  --list FILE    names, one per line ('#' starts a comment)\n"
    "  --json PREFIX  print the config's \"stimuli\" array, images at PREFIX/NAME.png\n";

typedef struct {
    char **names; /* owned, each owned */
    int n;
} NameList;

static void names_free(NameList *l)
{
    for (int i = 0; i < l->n; i++)
        free(l->names[i]);
    free(l->names);
    l->names = NULL;
    l->n = 0;
}

/* Adds name (borrowed; a trailing ".png" is dropped) after checking it.
 * where says where it came from, for the error message. */
static int names_add(NameList *l, const char *name, const char *where)
{
    size_t len = strlen(name);
    char *id = strdup(name);
    if (!id)
        return -1;
    if (len > 4 && !strcmp(id + len - 4, ".png"))
        id[len - 4] = '\0';
    if (!stimuli_valid_id(id)) {
        fprintf(stderr, "triad stimuli: %s: '%s' is not a valid stimulus id "
                        "(1-64 characters of A-Z a-z 0-9 . _ -)\n", where, name);
        free(id);
        return -1;
    }
    for (int i = 0; i < l->n; i++)
        if (!strcmp(l->names[i], id)) {
            fprintf(stderr, "triad stimuli: %s: '%s' is listed twice\n", where, id);
            free(id);
            return -1;
        }
    if (l->n == MAX_STIMULI) {
        fprintf(stderr, "triad stimuli: more than %d names\n", MAX_STIMULI);
        free(id);
        return -1;
    }
    if (l->n % 64 == 0) {
        char **grown = realloc(l->names, (size_t)(l->n + 64) * sizeof *grown);
        if (!grown) {
            free(id);
            return -1;
        }
        l->names = grown;
    }
    l->names[l->n++] = id;
    return 0;
}

/* Reads names from path: one per line, blank lines and '#' comments skipped. */
static int names_read(NameList *l, const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "triad stimuli: cannot open %s: %s\n", path, strerror(errno));
        return -1;
    }
    int rc = 0, lineno = 0;
    char line[512], where[600];
    while (rc == 0 && fgets(line, sizeof line, f)) {
        lineno++;
        char *hash = strchr(line, '#');
        if (hash)
            *hash = '\0';
        char *s = line, *e;
        while (*s == ' ' || *s == '\t')
            s++;
        e = s + strlen(s);
        while (e > s && (e[-1] == '\n' || e[-1] == '\r' || e[-1] == ' ' || e[-1] == '\t'))
            *--e = '\0';
        if (!*s)
            continue;
        snprintf(where, sizeof where, "%s:%d", path, lineno);
        rc = names_add(l, s, where);
    }
    fclose(f);
    return rc;
}

static char *join_path(const char *dir, const char *name)
{
    size_t len = strlen(dir) + strlen(name) + 6;
    char *p = malloc(len);
    if (p)
        snprintf(p, len, "%s/%s.png", dir, name);
    return p;
}

int cmd_stimuli(int argc, char **argv)
{
    const char *src = NULL, *dst = NULL, *list = NULL, *prefix = NULL;
    NameList names = {NULL, 0};
    int status = 1, width0 = 0, height0 = 0;
    StimuliOptions opt = {0, 0};
    char *json = NULL;

    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            fputs(usage_text, stdout);
            status = 0;
            goto cleanup;
        } else if (!strcmp(argv[i], "--color")) {
            opt.color = 1;
        } else if (!strcmp(argv[i], "--list") || !strcmp(argv[i], "--json")) {
            if (i + 1 == argc)
                goto usage;
            if (argv[i][2] == 'l')
                list = argv[++i];
            else
                prefix = argv[++i];
        } else if (argv[i][0] == '-' && argv[i][1]) {
            fprintf(stderr, "triad stimuli: unknown option '%s'\n", argv[i]);
            goto usage;
        } else if (!src) {
            src = argv[i];
        } else if (!dst) {
            dst = argv[i];
        } else if (names_add(&names, argv[i], "argument") < 0) {
            goto cleanup;
        }
    }
    if (!src || !dst || (list && names.n) || (!list && !names.n))
        goto usage;
    if (list && names_read(&names, list) < 0)
        goto cleanup;
    if (!names.n) {
        fprintf(stderr, "triad stimuli: %s lists no names\n", list);
        goto cleanup;
    }
    /* Nothing is written over a render or the list, e.g. DST_DIR = SRC_DIR:
     * all names are checked before the first file is written. */
    for (int i = 0; i < names.n; i++) {
        char *in = join_path(src, names.names[i]), *out = join_path(dst, names.names[i]), *err = NULL;
        const char *ins[] = {in, list};
        int bad = paths_check_outputs(ins, 2, (const char *const *)&out, 1, "DST_DIR", &err);
        if (bad)
            fprintf(stderr, "triad stimuli: %s\n", err);
        free(err);
        free(in);
        free(out);
        if (bad)
            goto cleanup;
    }
    if (mkdir(dst, 0777) < 0 && errno != EEXIST) {
        fprintf(stderr, "triad stimuli: cannot create %s: %s\n", dst, strerror(errno));
        goto cleanup;
    }

    for (int i = 0; i < names.n; i++) {
        char *in = join_path(src, names.names[i]), *out = join_path(dst, names.names[i]);
        char *err = NULL;
        int w = 0, h = 0;
        int rc = in && out ? stimuli_prepare(in, out, NULL, &opt, &w, &h, NULL, &err) : -1;
        if (rc < 0)
            fprintf(stderr, "triad stimuli: %s\n", err ? err : "out of memory");
        free(in);
        free(out);
        free(err);
        if (rc < 0)
            goto cleanup;
        if (i == 0) {
            width0 = w;
            height0 = h;
        } else if (w != width0 || h != height0) {
            /* Allowed, but the page lays images out as equals. */
            LOG(LOG_WARN, "stimuli: %s is %dx%d, %s is %dx%d", names.names[i], w, h,
                names.names[0], width0, height0);
        }
    }
    fprintf(stderr, "triad stimuli: wrote %d %s PNG(s) to %s\n", names.n,
            opt.color ? "colour" : "achromatic", dst);

    if (prefix) {
        json = stimuli_config_json((const char *const *)names.names, names.n, prefix);
        if (!json) {
            fprintf(stderr, "triad stimuli: out of memory\n");
            goto cleanup;
        }
        fputs(json, stdout);
    }
    status = 0;
    goto cleanup;

usage:
    fputs(usage_text, stderr);
    status = 2;
cleanup:
    free(json);
    names_free(&names);
    return status;
}
