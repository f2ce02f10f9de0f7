/* main.c: the `triad` command and its subcommands.
 * Each subcommand lives in its own cmd_*.c file; this table is the only place
 * that lists them. */
#include <stdio.h>
#include <string.h>

#include "commands.h"

typedef struct {
    const char *name;
    int (*run)(int argc, char **argv); /* argv[0] is the subcommand name */
    const char *usage;
} Command;

static const Command commands[] = {
    {"init", cmd_init, "DIR --stimuli IMAGE.png...   a new study folder (stimuli, texts, sized config)"},
    {"serve", cmd_serve, "CONFIG.json   serve the experiment (HTTP API, participant page)"},
    {"fit", cmd_fit, "fit a perceptual embedding (GNMDS, Eq. 7-9) to responses"},
    {"cv", cmd_cv, "choose lambda by cross-validation (Fig. 3), then fit"},
    {"eval", cmd_eval, "majority agreement of an embedding with held-out responses"},
    {"plot", cmd_plot, "embedding|cv|convergence FILE [--out F.pdf]   figures (PNG, SVG, PDF)"},
    {"stimuli", cmd_stimuli, "SRC DST (--list FILE | NAME...)   achromatic stimulus PNGs (paper §4)"},
    {"mturk", cmd_mturk, "question --url URL [--frame-height H]   ExternalQuestion XML for a HIT"},
    {"restore", cmd_restore, "BACKUP.db DATABASE.db [--force]   restore a backup (server stopped)"},
    {"import", cmd_import, "CONFIG FILE [--format classic|salmon]   add triplet data"},
    {"reconcile", cmd_reconcile, "CONFIG FILE   mark sessions confirmed/unmatched from MTurk/Prolific records"},
    {"simulate", cmd_simulate, "URL --workers N [--type T]   a simulated crowd plays HITs"},
    {"match-simulate", cmd_match_simulate, "URL --workers N   simulated matchers play a matching study"},
    {"space", cmd_space, "strips|image|brdf|info|serve   the perceptual space (paper §6-7)"},
    {NULL, NULL, NULL},
};

static void usage(FILE *out)
{
    fprintf(out, "usage: triad <command> [options]\n\ncommands:\n");
    for (const Command *c = commands; c->name; c++)
        fprintf(out, "  %-10s %s\n", c->name, c->usage);
}

int main(int argc, char **argv)
{
    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    for (const Command *c = commands; c->name; c++)
        if (!strcmp(argv[1], c->name))
            return c->run(argc - 1, argv + 1);
    fprintf(stderr, "triad: unknown command '%s'\n", argv[1]);
    usage(stderr);
    return 2;
}
