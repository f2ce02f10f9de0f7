/* cmd_init.c: `triad init DIR --stimuli IMAGE...`, a researcher's own study
 * folder.
 *
 *   triad init DIR [--color] [--size PX] [--title TEXT] [--static PAGE_DIR] --stimuli A.png B.png ...
 *   (options in any order; --stimuli takes the arguments up to the next option)
 *
 * DIR (new or empty, anywhere; typically outside the repository) gets
 *   stimuli/ID.png      each image converted (grey by default, --color keeps
 *                       colour), fitted to PX x PX (default 298, the page's size),
 *   stimuli/ID@2x.png   and at double size when the source is large enough (srcset),
 *   consent.html        the consent text, and
 *   instructions.html   the instructions, both to edit,
 *   config.json         a config sized from the number of stimuli N, the
 *                       reasoning in its "//" comments.
 * The page itself is not copied: static_dir points at the installed page. */
#define _XOPEN_SOURCE 700 /* realpath */
#include <dirent.h>
#include <errno.h>
#include <jansson.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "commands.h"
#include "stimuli.h"
#include "util.h"

#define MAX_IMAGES 4096

static const char usage_text[] =
    "usage: triad init DIR [--color] [--size PX] [--title TEXT] [--static PAGE_DIR] --stimuli IMAGE.png...\n"
    "  Creates the study folder DIR: converted stimuli, consent and instructions to edit,\n"
    "  and config.json sized for the number of images. Then: triad serve DIR/config.json\n"
    "  --color        keep the images' colour (default: grey, the mean of R, G, B; paper §4)\n"
    "  --size PX      fit the images within PX x PX pixels (default 298, the page's size)\n"
    "  --title TEXT   the study's title on the page\n"
    "  --static DIR   the installed participant page (default: ../static next to this\n"
    "                 triad binary, or $TRIAD_STATIC)\n";

/* Up to this many stimuli init ranks adaptive candidates by the top of their
 * EPIG (sampling.epig_targets 500, sample_power 0). */
#define INIT_EPIG_MAX_N 60

/* The sizes chosen for n stimuli (the rules are those of config/README.md). */
typedef struct {
    int64_t all;          /* n choose 3 distinct triplets */
    int test_trials, validation_trials, batch_size, responses, iterations;
    double min_consistency; /* one inconsistent repeat never rejects on its own */
    int64_t budget;       /* distinct triplets the experiment aims to ask */
} Sizing;

static Sizing size_for(int n)
{
    Sizing z;
    z.all = (int64_t)n * (n - 1) * (n - 2) / 6;
    /* 100 test trials as in the paper (§4), at most half the triplets: a
     * participant who sees most of a batch overshoots responses_per_triplet
     * while others are still at work (config_warn.c). */
    int64_t half = z.all / 2 > 0 ? z.all / 2 : 1;
    z.test_trials = half < 100 ? (int)half : 100;
    /* A tenth of them repeated (the paper's 10 of 100), at least 3 so that
     * one slip is not a failure; at most 80% consistency required (the
     * paper's), lower when one slip would already fall below it. */
    z.validation_trials = z.test_trials / 10 > 3 ? z.test_trials / 10 : z.test_trials < 3 ? z.test_trials : 3;
    double one_slip = floor(100.0 * (z.validation_trials - 1) / z.validation_trials) / 100.0;
    z.min_consistency = one_slip < 0.8 ? one_slip : 0.8;
    /* The paper's batch is 4 x test_trials (400); at most all triplets, and a
     * multiple of test_trials so a batch takes a whole number of participants. */
    int64_t b = 4LL * z.test_trials;
    if (b > z.all)
        b = z.all / z.test_trials * z.test_trials;
    z.batch_size = (int)b;
    /* The budget, in triplet-asks of 5 answers: about twice all triplets for
     * small N (the paper: 15 x 400 = 6000 for N = 27, 2925 triplets), growing
     * as N ln N beyond (the order of triplets an embedding needs, Jamieson &
     * Nowak 2011). */
    double nln = n * log((double)n), ref = 27 * log(27.0);
    int64_t by_n = (int64_t)ceil(6000.0 * nln / ref);
    z.budget = 2 * z.all < by_n ? 2 * z.all : by_n;
    /* Every batch after the first asks triplets not asked before (the
     * adaptive selector picks among unasked ones), so at most all/batch_size
     * batches can be full; a smaller batch could not give each participant
     * test_trials distinct triplets and would stall. */
    int64_t it = (z.budget + z.batch_size - 1) / z.batch_size, fresh = z.all / z.batch_size;
    if (it > fresh)
        it = fresh;
    z.iterations = (int)(it < 1 ? 1 : it > 100 ? 100 : it);
    /* 5 answers per triplet as in the paper; more when the batches cannot
     * hold the budget, so the experiment still collects about 5 x budget
     * answers (at most 20 per triplet). */
    int64_t slots = (int64_t)z.iterations * z.batch_size;
    int64_t r = (5 * z.budget + slots - 1) / slots;
    z.responses = (int)(r < 5 ? 5 : r > 20 ? 20 : r);
    return z;
}

static int write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "wx"); /* never overwrite */
    if (!f)
        return -1;
    int ok = fputs(text, f) >= 0;
    return fclose(f) == 0 && ok ? 0 : -1;
}

/* The installed page: --static, $TRIAD_STATIC, ../static next to the binary,
 * /usr/share/triad/static; the first holding index.html. */
static int find_static(const char *given, char out[PATH_MAX])
{
    char exe[PATH_MAX], cand[PATH_MAX + 32];
    const char *tries[4] = {given, getenv("TRIAD_STATIC"), NULL, "/usr/share/triad/static"};
    if (realpath("/proc/self/exe", exe)) {
        char *slash = strrchr(exe, '/');
        if (slash) {
            *slash = '\0';
            snprintf(cand, sizeof cand, "%s/../static", exe);
            tries[2] = cand;
        }
    }
    for (int i = 0; i < 4; i++) {
        if (!tries[i] || !tries[i][0])
            continue;
        char idx[PATH_MAX + 16];
        snprintf(idx, sizeof idx, "%s/index.html", tries[i]);
        if (access(idx, R_OK) == 0 && realpath(tries[i], out))
            return 0;
        if (i == 0)
            return -1; /* an explicit --static must be right */
    }
    return -1;
}

static int dir_is_empty(const char *path)
{
    DIR *d = opendir(path);
    if (!d)
        return 0;
    struct dirent *e;
    int empty = 1;
    while (empty && (e = readdir(d)))
        empty = !strcmp(e->d_name, ".") || !strcmp(e->d_name, "..");
    closedir(d);
    return empty;
}

static const char consent_default[] =
    "<!-- consent.html: the consent text of your study, shown before anything else.\n"
    "     Plain HTML (no scripts). Replace every [bracketed] part; your ethics board's\n"
    "     wording goes here. The estimated duration and the contact are added by the page. -->\n"
    "<p>You are invited to take part in a research study on [what the study is about, e.g.\n"
    "  how people perceive the appearance of materials]. You will see three pictures at a\n"
    "  time and choose the two that look most alike.</p>\n"
    "<ul>\n"
    "  <li>Taking part is voluntary. You can stop at any time by closing this page.</li>\n"
    "  <li>We record your choices and response times, together with your platform id. We do\n"
    "    not ask for your name. [How the anonymised answers will be stored and published.]</li>\n"
    "  <li>There are no known risks beyond those of ordinary computer use.</li>\n"
    "  <li>A few simple practice questions come first. If too many of them are answered\n"
    "    wrongly, the study ends early.</li>\n"
    "  <li>[Payment, and the research institution responsible for the study.]</li>\n"
    "</ul>\n";

static const char instructions_default[] =
    "<!-- instructions.html: shown after consent and in the MTurk preview. Plain HTML. -->\n"
    "<p>Each screen shows <strong>three pictures</strong>. Pick the <strong>two that look most\n"
    "  alike</strong> to you. Any two may be the answer. There is no time limit.</p>\n"
    "<p>So that each picture is looked at carefully, the choices unlock a few seconds after\n"
    "  the pictures appear. A countdown shows when.</p>\n"
    "<ul>\n"
    "  <li><strong>Mouse or touch:</strong> tap two pictures, then press <em>Confirm</em>.</li>\n"
    "  <li><strong>Keyboard:</strong> press <kbd>1</kbd>, <kbd>2</kbd> or <kbd>3</kbd> to select a\n"
    "    picture (press again to deselect), then <kbd>Enter</kbd> to confirm.</li>\n"
    "</ul>\n"
    "<p>The first few screens are practice with an obvious answer, and you will be told whether\n"
    "  your choice was right. Then the study itself starts.</p>\n";

/* Sets key and its "// key" comment in obj (both copied). */
static void put(json_t *obj, const char *key, json_t *value, const char *comment)
{
    if (comment) {
        char ck[96];
        snprintf(ck, sizeof ck, "// %s", key);
        json_object_set_new(obj, ck, json_string(comment));
    }
    json_object_set_new(obj, key, value);
}

static json_t *config_json(const char *name, const char *title, const char *static_root,
                           char **ids, int *has_2x, int n, int color, const Sizing *z)
{
    char c[1024];
    json_t *root = json_object(), *o;
    snprintf(c, sizeof c,
             "Made by `triad init` from %d %s images. Every key is described in config/README.md "
             "of triad. Keys starting with // are comments. Relative paths are relative to this "
             "file's folder. Serve it with: triad serve config.json",
             n, color ? "colour" : "grey");
    json_object_set_new(root, "//", json_string(c));
    put(root, "name", json_string(name), "Shown on the dashboard and in exports.");
    put(root, "listen", json_pack("{s:s, s:i}", "address", "127.0.0.1", "port", 8080),
        "Local only. Behind the shipped nginx config (config/nginx/) keep 127.0.0.1.");
    put(root, "public_url", json_string(""),
        "The https address participants use, e.g. https://study.example.org; empty = the listen address.");
    put(root, "database", json_string("study.db"), "The answers; created at the first start.");
    put(root, "admin_token_env", json_string("TRIAD_ADMIN_TOKEN"),
        "The environment variable holding the dashboard's token (at least 16 characters).");
    put(root, "static_dir", json_string(static_root),
        "The installed participant page (not copied into the study).");
    put(root, "stimuli_dir", json_string("stimuli"),
        "This study's images, served at /study/.");

    o = json_object();
    put(o, "title", json_string(title), "The page's title.");
    put(o, "contact", json_string(""),
        "Who participants write to (name and e-mail); shown on the consent and error screens. Fill it in.");
    put(o, "consent_file", json_string("consent.html"), "The consent text: edit it.");
    put(o, "instructions_file", json_string("instructions.html"), "The instructions: edit them.");
    put(o, "item", json_string("picture"), "What one stimulus is called on the page.");
    put(o, "items", json_string("pictures"), "... and several.");
    put(o, "break_every", json_integer(z->test_trials >= 60 ? 40 : 0),
        "A rest break every this many questions; 0 = none.");
    put(o, "show_time_remaining", json_true(), "Show the estimated time left during the study.");
    put(o, "seconds_per_trial", json_integer(4),
        "Seconds per trial beyond delay_ms, for the duration the page announces.");
    put(o, "fallback_code", json_string(""),
        "A completion code shown on the error page if our server fails (non-Prolific); empty = none.");
    put(o, "kiosk", json_false(), "Lab use: no platform ids, a fresh participant after each session.");
    json_t *pv = json_array();
    for (int i = 0; i < 3; i++)
        json_array_append_new(pv, json_string(ids[i]));
    put(o, "preview", pv, "The three stimuli of the MTurk preview's example screen.");
    put(o, "questions", json_pack("[{s:s, s:s, s:s, s:b}]", "id", "comments", "label",
                                  "Any comments on the study? (optional)", "type", "text",
                                  "required", 0),
        "The end-of-study questions step: [{id, label, type: text|number|choice, options, required}]; [] = none.");
    put(root, "study", o, "What the participant page shows.");

    put(root, "prolific",
        json_pack("{s:s, s:s, s:s}", "completed_code", "", "screened_out_code", "", "failure_code", ""),
        "Prolific's fixed completion codes from your study's settings: completed (finished), "
        "screened_out (failed the practice), failure_code (our server failed). Empty = a random code per session.");

    json_t *st = json_array();
    for (int i = 0; i < n; i++) {
        char img[96], img2[100];
        snprintf(img, sizeof img, "%s.png", ids[i]);
        snprintf(img2, sizeof img2, "%s@2x.png", ids[i]);
        json_t *e = json_pack("{s:s, s:s}", "id", ids[i], "image", img);
        if (has_2x[i])
            json_object_set_new(e, "image_2x", json_string(img2));
        json_array_append_new(st, e);
    }
    put(root, "stimuli", st, "One entry per image; image (and image_2x) under stimuli_dir.");

    /* Training: two copies of one stimulus and a different third (an obvious
     * answer), the pair in each of the three position pairs in turn. */
    json_t *tr = json_array();
    for (int i = 0; i < 10; i++) {
        const char *a = ids[i % n], *b = ids[(i % n + n / 2 + (n % 2 == 0 ? 0 : 1)) % n];
        if (a == b)
            b = ids[(i + 1) % n];
        json_t *e;
        if (i % 3 == 0)
            e = json_pack("{s:[s,s,s], s:[i,i]}", "stimuli", a, a, b, "pair", 0, 1);
        else if (i % 3 == 1)
            e = json_pack("{s:[s,s,s], s:[i,i]}", "stimuli", a, b, a, "pair", 0, 2);
        else
            e = json_pack("{s:[s,s,s], s:[i,i]}", "stimuli", b, a, a, "pair", 1, 2);
        json_array_append_new(tr, e);
    }
    put(root, "training", tr,
        "Practice triplets with a known answer: two copies of one stimulus and a different one.");

    o = json_object();
    put(o, "delay_ms", json_integer(3000), "Choices unlock 3 s after the pictures appear (paper §4).");
    put(o, "training_trials", json_integer(10), "All 10 practice triplets first.");
    put(o, "training_max_errors", json_integer(2), "More than 2 wrong practice answers ends the session.");
    snprintf(c, sizeof c,
             "%d stimuli give %lld distinct triplets; each participant answers %d of them "
             "(the paper's 100, at most half of all triplets).",
             n, (long long)z->all, z->test_trials);
    put(o, "test_trials", json_integer(z->test_trials), c);
    put(o, "validation_trials", json_integer(z->validation_trials),
        "Hidden repeats of earlier test triplets (a tenth, at least 3), to check consistency.");
    snprintf(c, sizeof c, "Below %.0f%% consistent repeats the answers are rejected (the paper's 80%%, "
             "or less so that one inconsistent repeat alone never rejects).", 100 * z->min_consistency);
    put(o, "validation_min_consistency", json_real(z->min_consistency), c);
    put(o, "assignment_timeout_s", json_integer(3600), "An abandoned session gives its triplets back after an hour.");
    put(o, "allow_repeat_workers", json_false(), "One session per participant.");
    put(o, "completion_code", json_string(""), "Empty: a random code per session (MTurk, other platforms).");
    put(root, "protocol", o, "The participant protocol (paper §4).");

    o = json_object();
    int per_batch = (int)((int64_t)z->batch_size * z->responses / z->test_trials);
    snprintf(c, sizeof c,
             "The paper's 4 x test_trials, at most the %lld triplets, and a multiple of test_trials: "
             "a batch takes exactly %d accepted participants (batch_size x responses_per_triplet / "
             "test_trials), and test_trials <= batch_size, so every participant always gets %d "
             "distinct triplets of the current batch and no batch can stall.",
             (long long)z->all, per_batch, z->test_trials);
    put(o, "batch_size", json_integer(z->batch_size), c);
    snprintf(c, sizeof c,
             "The paper's 5 answers per triplet, raised so that the experiment collects about "
             "5 x %lld answers (the budget below) when the batches cannot hold that many triplets "
             "(at most 20).",
             (long long)z->budget);
    put(o, "responses_per_triplet", json_integer(z->responses), c);
    snprintf(c, sizeof c,
             "Budget: %lld triplet-asks = min(2 x all triplets, 6000 x N ln N / (27 ln 27)) "
             "(6000 = the paper's 15 x 400 for N = 27). Batches = budget / batch_size, but at "
             "most all triplets / batch_size = %lld, because every later batch asks triplets not "
             "asked before and a short batch would stall. %d batches x %d participants = %d "
             "accepted participants in all. Raise it only with more stimuli.",
             (long long)z->budget, (long long)(z->all / z->batch_size), z->iterations, per_batch,
             z->iterations * per_batch);
    put(o, "max_iterations", json_integer(z->iterations), c);
    put(o, "min_mean_info_gain", json_real(1e-6), "Or stop when a new batch would gain less than this (bits).");
    put(o, "selector", json_string(z->iterations > 1 ? "adaptive" : "random"),
        z->iterations > 1 ? "Batch 1 random, later batches the most informative triplets by the ranking below (§4)."
                          : "One batch holds all the triplets there are, so there is nothing to choose "
                            "adaptively: random (adaptive needs 2 batches or more, about 20 stimuli).");
    /* The ranking rule by size, as measured (tests/README.md, "Adaptive on
     * MERL truths"): the top of the EPIG ranking saves more up to N = 60 and
     * falls behind random early at N = 100. */
    int epig = z->iterations > 1 && n <= INIT_EPIG_MAX_N;
    put(o, "epig_targets", json_integer(epig ? 500 : 0),
        epig ? "Up to 60 stimuli: rank candidates by what their answer tells about 500 random "
               "triplets' answers (EPIG), and take the top (sample_power 0); measured cheaper than "
               "the information gain there."
        : z->iterations > 1 ? "Above 60 stimuli: rank candidates by their information gain (EPIG "
                              "measured behind random early at N = 100)."
                            : "Unused: one batch, drawn at random.");
    put(o, "sample_power", json_integer(epig ? 0 : 1),
        epig ? "0: the top of the ranking." : "1: a draw in proportion to the information gain (a diverse batch).");
    put(o, "lambda", json_integer(26),
        "GNMDS trace weight (Eq. 7) while collecting; final_cv picks the final one.");
    put(o, "final_cv", json_true(),
        "At the end, choose lambda by cross-validation on all answers (§5.2) and fit there.");
    put(o, "dimensions", json_integer(0), "0: the smallest dimension holding 99% of the variance.");
    put(o, "seed", json_integer(0), "0: seeded from the clock.");
    put(root, "sampling", o, "Batches and adaptive sampling (§4, §5); sized from the number of stimuli.");
    return root;
}

int cmd_init(int argc, char **argv)
{
    const char *dir = NULL, *title = "Which two look most alike?", *given_static = NULL;
    int color = 0, size = 298, status = 1, n = 0, seen_stimuli = 0;
    const char **images = NULL; /* the --stimuli arguments */
    char **ids = NULL;
    int *has_2x = NULL;
    char static_root[PATH_MAX], path[PATH_MAX + 200], path2[PATH_MAX + 200];
    json_t *cfg = NULL;
    char *text = NULL;

    /* Options may come anywhere: --stimuli takes the arguments up to the
     * next option (a shell glob's files; name one starting with '-' as ./-x.png). */
    images = calloc((size_t)argc, sizeof *images);
    if (!images)
        goto oom;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            fputs(usage_text, stdout);
            status = 0;
            goto cleanup;
        } else if (!strcmp(argv[i], "--color") || !strcmp(argv[i], "--colour")) {
            color = 1;
        } else if (!strcmp(argv[i], "--stimuli")) {
            seen_stimuli = 1;
            while (i + 1 < argc && argv[i + 1][0] != '-')
                images[n++] = argv[++i];
        } else if ((!strcmp(argv[i], "--size") || !strcmp(argv[i], "--title") ||
                    !strcmp(argv[i], "--static")) && i + 1 < argc) {
            const char *v = argv[++i];
            if (argv[i - 1][2] == 's' && argv[i - 1][3] == 'i') {
                char *end;
                long sz = strtol(v, &end, 10);
                if (*end || sz < 16 || sz > 4096) {
                    fprintf(stderr, "triad init: --size must be 16-4096 pixels\n");
                    status = 2;
                    goto cleanup;
                }
                size = (int)sz;
            } else if (argv[i - 1][2] == 't') {
                title = v;
            } else {
                given_static = v;
            }
        } else if (argv[i][0] == '-') {
            fprintf(stderr, "triad init: unknown option '%s'\n%s", argv[i], usage_text);
            status = 2;
            goto cleanup;
        } else if (!dir) {
            dir = argv[i];
        } else {
            fprintf(stderr, "triad init: unexpected '%s' (images go after --stimuli)\n%s", argv[i], usage_text);
            status = 2;
            goto cleanup;
        }
    }
    if (!dir || !seen_stimuli) {
        fputs(usage_text, stderr);
        status = 2;
        goto cleanup;
    }
    if (n < 3 || n > MAX_IMAGES) {
        fprintf(stderr, "triad init: need 3 to %d images after --stimuli, got %d\n", MAX_IMAGES, n);
        status = 2;
        goto cleanup;
    }
    if (!title[0] || strlen(title) > 200) {
        fprintf(stderr, "triad init: --title must be 1-200 characters\n");
        status = 2;
        goto cleanup;
    }
    if (find_static(given_static, static_root) < 0) {
        fprintf(stderr, "triad init: cannot find the installed participant page (index.html)%s%s;"
                        " give it with --static DIR (the repository's static/)\n",
                given_static ? " in " : "", given_static ? given_static : "");
        goto cleanup;
    }
    ids = calloc((size_t)n, sizeof *ids);
    has_2x = calloc((size_t)n, sizeof *has_2x);
    if (!ids || !has_2x)
        goto oom;
    /* Check every name before touching the disk. */
    for (int i = 0; i < n; i++) {
        const char *src = images[i], *base = strrchr(src, '/');
        base = base ? base + 1 : src;
        size_t len = strlen(base);
        if (len < 5 || strcmp(base + len - 4, ".png")) {
            fprintf(stderr, "triad init: %s: not a .png file (convert other formats to PNG first)\n", src);
            goto cleanup;
        }
        ids[i] = xasprintf("%.*s", (int)(len - 4), base);
        if (!ids[i])
            goto oom;
        if (!stimuli_valid_id(ids[i]) || strchr(ids[i], '@')) {
            fprintf(stderr, "triad init: %s: the name '%s' must be 1-64 characters of A-Z a-z 0-9 . _ - "
                            "(it becomes the stimulus id)\n", src, ids[i]);
            goto cleanup;
        }
        for (int j = 0; j < i; j++)
            if (!strcmp(ids[j], ids[i])) {
                fprintf(stderr, "triad init: two images are named %s.png (%s and %s)\n", ids[i],
                        images[j], src);
                goto cleanup;
            }
    }
    struct stat st;
    if (stat(dir, &st) == 0) {
        if (!S_ISDIR(st.st_mode) || !dir_is_empty(dir)) {
            fprintf(stderr, "triad init: %s exists and is not an empty folder; nothing was changed\n", dir);
            goto cleanup;
        }
    } else if (mkdir(dir, 0777) < 0) {
        fprintf(stderr, "triad init: cannot create %s: %s\n", dir, strerror(errno));
        goto cleanup;
    }
    snprintf(path, sizeof path, "%s/stimuli", dir);
    if (mkdir(path, 0777) < 0) {
        fprintf(stderr, "triad init: cannot create %s: %s\n", path, strerror(errno));
        goto cleanup;
    }
    StimuliOptions opt = {color, size};
    int n_2x = 0;
    for (int i = 0; i < n; i++) {
        char *err = NULL;
        snprintf(path, sizeof path, "%s/stimuli/%s.png", dir, ids[i]);
        snprintf(path2, sizeof path2, "%s/stimuli/%s@2x.png", dir, ids[i]);
        if (stimuli_prepare(images[i], path, path2, &opt, NULL, NULL, &has_2x[i], &err) < 0) {
            fprintf(stderr, "triad init: %s: %s\n", images[i], err ? err : "out of memory");
            free(err);
            goto cleanup;
        }
        n_2x += has_2x[i];
    }
    Sizing z = size_for(n);
    const char *slash = strrchr(dir, '/');
    char name[80];
    snprintf(name, sizeof name, "%s", slash && slash[1] ? slash + 1 : dir);
    for (char *p = name; *p; p++)
        if (*p == '/')
            *p = '\0';
    cfg = config_json(name[0] ? name : "study", title, static_root, ids, has_2x, n, color, &z);
    text = cfg ? json_dumps(cfg, JSON_INDENT(2)) : NULL;
    if (!text)
        goto oom;
    snprintf(path, sizeof path, "%s/config.json", dir);
    char *with_nl = xasprintf("%s\n", text);
    int wrc = with_nl ? write_text(path, with_nl) : -1;
    free(with_nl);
    snprintf(path2, sizeof path2, "%s/consent.html", dir);
    if (wrc < 0 || write_text(path2, consent_default) < 0) {
        fprintf(stderr, "triad init: cannot write %s: %s\n", wrc < 0 ? path : path2, strerror(errno));
        goto cleanup;
    }
    snprintf(path2, sizeof path2, "%s/instructions.html", dir);
    if (write_text(path2, instructions_default) < 0) {
        fprintf(stderr, "triad init: cannot write %s: %s\n", path2, strerror(errno));
        goto cleanup;
    }
    printf("triad init: %s: %d %s stimuli (%d also at 2x), %lld triplets\n", dir, n,
           color ? "colour" : "grey", n_2x, (long long)z.all);
    printf("  per participant: %d practice + %d test + %d repeats; batches of %d triplets x %d answers;"
           " at most %d batches\n", 10, z.test_trials, z.validation_trials, z.batch_size, z.responses,
           z.iterations);
    printf("next:\n  edit %s/consent.html, %s/instructions.html and study.contact in %s/config.json\n"
           "  export TRIAD_ADMIN_TOKEN=$(head -c 18 /dev/urandom | base64)\n"
           "  triad serve %s/config.json\n", dir, dir, dir, dir);
    status = 0;
    goto cleanup;
oom:
    fprintf(stderr, "triad init: out of memory\n");
cleanup:
    for (int i = 0; ids && i < n; i++)
        free(ids[i]);
    free(ids);
    free(has_2x);
    free(images);
    free(text);
    json_decref(cfg);
    return status;
}
