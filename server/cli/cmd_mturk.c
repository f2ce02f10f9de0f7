/* cmd_mturk.c: `triad mturk question`, the ExternalQuestion XML for a HIT.
 * The XML goes into CreateHIT's Question parameter (aws mturk create-hit
 * --question file://question.xml); see server/README.md, "Platforms", "MTurk". */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "config.h"
#include "mturk.h"
#include "util.h"

static void mturk_usage(FILE *out)
{
    fprintf(out,
            "usage: triad mturk question (--url URL | --config CONFIG.json) [--frame-height H]\n"
            "                            [--allow-http] [-o FILE]\n"
            "  Writes the ExternalQuestion XML for the participant page at URL (https).\n"
            "  --config        the page of this study: its public_url (with the entry key,\n"
            "                  and match.html for a matching study)\n"
            "  --frame-height  frame height in pixels (default 800; 0 = fit the window)\n"
            "  --allow-http    accept an http:// URL (local dry runs; MTurk itself refuses it)\n"
            "  -o FILE         write to FILE instead of standard output\n");
}

/* Parses a non-negative decimal integer; -1 if it is not one. */
static int parse_height(const char *s)
{
    char *end = NULL;
    long v = strtol(s, &end, 10);
    if (!*s || *end || v < 0 || v > 100000)
        return -1;
    return (int)v;
}

int cmd_mturk(int argc, char **argv)
{
    const char *url = NULL, *outpath = NULL, *config = NULL;
    int height = 800, allow_http = 0, rc = 1;
    char *xml = NULL, *err = NULL, *from_config = NULL;

    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help")) {
        mturk_usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    if (strcmp(argv[1], "question")) {
        fprintf(stderr, "triad mturk: unknown subcommand '%s'\n", argv[1]);
        mturk_usage(stderr);
        return 2;
    }
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--url") && i + 1 < argc)
            url = argv[++i];
        else if (!strcmp(a, "--config") && i + 1 < argc)
            config = argv[++i];
        else if (!strcmp(a, "--frame-height") && i + 1 < argc) {
            height = parse_height(argv[++i]);
            if (height < 0) {
                fprintf(stderr, "triad mturk: --frame-height wants 0..100000 pixels, got '%s'\n",
                        argv[i]);
                return 2;
            }
        } else if (!strcmp(a, "--allow-http"))
            allow_http = 1;
        else if (!strcmp(a, "-o") && i + 1 < argc)
            outpath = argv[++i];
        else if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            mturk_usage(stdout);
            return 0;
        } else {
            fprintf(stderr, "triad mturk: unexpected argument '%s'\n", a);
            mturk_usage(stderr);
            return 2;
        }
    }
    if (url && config) {
        fprintf(stderr, "triad mturk: give --url or --config, not both\n");
        return 2;
    }
    if (config) {
        Config *cfg = config_load(config, &err);
        if (!cfg) {
            fprintf(stderr, "triad mturk: %s\n", err);
            goto cleanup;
        }
        if (!cfg->public_url_set)
            fprintf(stderr, "triad mturk: %s: public_url is not set: set it to the https address "
                            "participants reach (config/README.md)\n", config);
        else
            from_config = xasprintf("%s/%s%s%s", cfg->public_url, cfg->matching ? "match.html" : "",
                                    cfg->access.entry_key[0] ? "?key=" : "", cfg->access.entry_key);
        config_free(cfg);
        if (!from_config)
            goto cleanup;
        url = from_config;
    }
    if (!url) {
        fprintf(stderr, "triad mturk: --url or --config is required\n");
        mturk_usage(stderr);
        return 2;
    }
    if (mturk_external_question(url, height, allow_http, &xml, &err) < 0) {
        fprintf(stderr, "triad mturk: %s\n", err);
        goto cleanup;
    }
    FILE *out = outpath ? fopen(outpath, "w") : stdout;
    if (!out) {
        perror(outpath);
        goto cleanup;
    }
    int werr = fputs(xml, out) < 0;
    if (outpath)
        werr |= fclose(out) != 0;
    else
        werr |= fflush(out) != 0;
    if (werr) {
        fprintf(stderr, "triad mturk: write failed\n");
        goto cleanup;
    }
    rc = 0;
cleanup:
    free(from_config);
    free(xml);
    free(err);
    return rc;
}
