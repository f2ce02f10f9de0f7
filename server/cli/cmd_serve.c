/* cmd_serve.c: `triad serve CONFIG`: load and check the config, bind the
 * port, open and migrate the database, make sure batch 1 exists, start the
 * scheduler and the HTTP daemon, print where to go, and shut down cleanly on
 * SIGINT/SIGTERM. */
#define _XOPEN_SOURCE 700 /* realpath */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <malloc.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "access.h"
#include "auth.h"
#include "commands.h"
#include "config.h"
#include "config_ready.h"
#include "config_warn.h"
#include "handlers.h"
#include "http.h"
#include "log.h"
#include "match_app.h"
#include "scheduler.h"
#include "selector_table.h"
#include "space_live.h"
#include "store.h"
#include "store_writer.h"
#include "util.h"
#include "wire_images.h"

/* One server per database: two would both run a scheduler and sweep each
 * other's sessions. A POSIX record lock on DATABASE.lock, held while we run
 * (released by the kernel however the process ends). Returns the fd or -1. */
static int lock_database(const char *database, char **err)
{
    char *path = xasprintf("%s.lock", database);
    int fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
        set_err(err, "cannot open %s: %s", path, strerror(errno));
        free(path);
        return -1;
    }
    struct flock fl = {.l_type = F_WRLCK, .l_whence = SEEK_SET};
    if (fcntl(fd, F_SETLK, &fl) < 0) {
        set_err(err, "database %s is in use by another triad serve (lock %s held)", database, path);
        close(fd);
        fd = -1;
    }
    free(path);
    return fd;
}

/* The start-up check of what the participant page needs: the
 * installed page (static_dir/index.html) and every local file it links
 * (src="..." and href="..." without a scheme), and that the database does
 * not lie in a served folder. The stimuli, consent and instructions files
 * were checked by config_load. */
static int check_served_files(const Config *cfg, const char *static_root, const char *study_root,
                              char **err)
{
    char *index = xasprintf("%s/index.html", static_root);
    FILE *f = index ? fopen(index, "r") : NULL;
    if (!f) {
        set_err(err, "%s: static_dir: %s/index.html is missing (static_dir is the installed page, "
                "e.g. the repository's static/)", cfg->path, cfg->static_dir);
        free(index);
        return -1;
    }
    free(index);
    char line[4096];
    int rc = 0;
    while (rc == 0 && fgets(line, sizeof line, f)) {
        for (const char *p = line; rc == 0 && (p = strstr(p, "=\"")) != NULL; p += 2) {
            int is_link = (p - line >= 3 && !strncmp(p - 3, "src", 3)) ||
                          (p - line >= 4 && !strncmp(p - 4, "href", 4));
            const char *v = p + 2;
            size_t n = strcspn(v, "\"?#");
            if (!is_link || n == 0 || n > 512 || memchr(v, ':', n) || v[0] == '/')
                continue;
            char *file = xasprintf("%s/%.*s", static_root, (int)n, v);
            if (file && access(file, R_OK) != 0) {
                set_err(err, "%s: static_dir: index.html links %.*s, which is missing", cfg->path,
                        (int)n, v);
                rc = -1;
            }
            free(file);
        }
    }
    fclose(f);
    if (rc < 0)
        return -1;
    char dbdir[PATH_MAX];
    const char *slash = strrchr(cfg->database, '/');
    char *d = slash ? xasprintf("%.*s", (int)(slash - cfg->database), cfg->database) : xstrdup(".");
    int resolved = d && realpath(d[0] ? d : "/", dbdir) != NULL;
    free(d);
    for (int k = 0; resolved && k < 2; k++) {
        const char *root = k ? study_root : static_root;
        size_t n = root ? strlen(root) : 0;
        if (root && !strncmp(dbdir, root, n) && (dbdir[n] == '/' || dbdir[n] == '\0')) {
            set_err(err, "%s: database: %s lies in a served folder (%s): anyone could download it",
                    cfg->path, cfg->database, root);
            return -1;
        }
    }
    return 0;
}

int cmd_serve(int argc, char **argv)
{
    if (argc != 2 || argv[1][0] == '-') {
        fprintf(stderr, "usage: triad serve CONFIG.json\n"
                        "  Serves the experiment described by CONFIG (see config/example.json).\n");
        return 2;
    }
    int rc = 1, port = 0, lock_fd = -1, listen_fd = -1;
    char *err = NULL;
    char static_root[PATH_MAX], study_root[PATH_MAX];
    Config *cfg = NULL;
    Store *store = NULL;
    Scheduler *sch = NULL;
    StoreWriter *writer = NULL;
    Deadlines *deadlines = NULL;
    struct MHD_Daemon *d = NULL;
    Selector sel = {0};
    WireImages *wire = NULL;
    Access *access = NULL;
    SpaceLive *space = NULL;
    SpaceView *match_view = NULL; /* kind matching: the space the study is set in, held */
    MatchApp *match = NULL;

    /* SIGINT/SIGTERM are taken by sigwait below; every thread started from
     * here on inherits the blocked mask. */
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGINT);
    sigaddset(&sigs, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);
    signal(SIGPIPE, SIG_IGN);
    /* SQLite frees its statement journals and temporary b-trees after every
     * operation; glibc would hand that memory back with madvise each time
     * (a TLB shootdown on every core: more than a third of the server's CPU
     * under load). Keep up to 64 MB of free memory instead. */
    mallopt(M_TRIM_THRESHOLD, 64 << 20);
    mallopt(M_MMAP_THRESHOLD, 4 << 20);

    cfg = config_load(argv[1], &err);
    if (!cfg)
        goto cleanup;
    char **warn = NULL; /* sizes that cannot work well: logged, not fatal */
    int n_warn = config_warnings(cfg, &warn);
    for (int i = 0; i < n_warn; i++) {
        LOG(LOG_WARN, "%s: %s", cfg->path, warn[i]);
        free(warn[i]);
    }
    free(warn);
    char **missing = NULL; /* what real participants need: stated loudly, not fatal */
    int n_missing = config_not_ready(cfg, &missing);
    for (int i = 0; i < n_missing; i++) {
        LOG(LOG_WARN, "%s: NOT READY FOR PARTICIPANTS: %s", cfg->path, missing[i]);
        free(missing[i]);
    }
    free(missing);
    const char *token = getenv(cfg->admin_token_env);
    if (!token || strlen(token) < AUTH_MIN_TOKEN_LEN) {
        set_err(&err, "%s: admin_token_env: the environment variable %s must hold the admin token"
                " (at least %d characters)", cfg->path, cfg->admin_token_env, AUTH_MIN_TOKEN_LEN);
        goto cleanup;
    }
    if (!realpath(cfg->static_dir, static_root)) {
        set_err(&err, "%s: static_dir: cannot resolve %s", cfg->path, cfg->static_dir);
        goto cleanup;
    }
    if (cfg->stimuli_dir[0] && !realpath(cfg->stimuli_dir, study_root)) {
        set_err(&err, "%s: stimuli_dir: cannot resolve %s", cfg->path, cfg->stimuli_dir);
        goto cleanup;
    }
    if (check_served_files(cfg, static_root, cfg->stimuli_dir[0] ? study_root : NULL, &err) < 0)
        goto cleanup;
    int matching = cfg->matching != NULL; /* no triplets, no batches, no scheduler */
    if (!matching && selector_create(cfg->sampling.selector, cfg, &sel, &err) < 0) {
        char *e = xasprintf("%s: %s", cfg->path, err);
        free(err);
        err = e;
        goto cleanup;
    }
    /* the stimuli as served; a matching study shows no triplet trials */
    if (!matching) {
        wire = wire_images_load(cfg, &err);
        if (!wire) {
            char *e = xasprintf("%s: %s", cfg->path, err);
            free(err);
            err = e;
            goto cleanup;
        }
        LOG(LOG_INFO, "stimuli on the wire: %d x %d variant%s, %zu bytes in memory", cfg->n_stimuli,
            wire_images_variants(wire), wire_images_variants(wire) > 1 ? "s" : "",
            wire_images_bytes(wire));
    }
    access = access_new(&cfg->access);
    if (!access) {
        set_err(&err, "out of memory");
        goto cleanup;
    }
    /* The port first: a port in use must fail before anything is written. */
    listen_fd = http_listen(cfg, &port, &err);
    if (listen_fd < 0)
        goto cleanup;
    lock_fd = lock_database(cfg->database, &err);
    if (lock_fd < 0)
        goto cleanup;
    store = store_open(cfg->database, &err);
    if (!store || store_bind_config(store, cfg, &err) < 0 ||
        (!matching && batch_ensure_first(store, cfg, &err) < 0))
        goto cleanup;
    sch = matching ? NULL : scheduler_start(store, cfg, &sel, &err);
    if (!sch && !matching)
        goto cleanup;
    writer = store_writer_start(store, STORE_WRITER_MAX_BATCH, &err);
    if (!writer)
        goto cleanup;
    deadlines = deadlines_start(cfg->listen_request_timeout_s, &err);
    if (!deadlines)
        goto cleanup;
    char sp_emb[PATH_MAX], sp_img[PATH_MAX], sp_brdf[PATH_MAX]; /* the perceptual space */
    SpaceLiveOptions spo = space_live_options(cfg, store, sp_emb, sp_img, sp_brdf);
    space = space_live_new(&spo, &err);
    if (!space)
        goto cleanup;
    if (matching) { /* the study is set and measured in the space it starts with */
        const char *why = NULL;
        if (!(match_view = space_live_acquire(space, &why))) {
            set_err(&err, "%s: a matching study needs a perceptual space (space.embedding): %s",
                    cfg->path, why ? why : "none");
            goto cleanup;
        }
        match = match_app_new(store, cfg, space_view_space(match_view), spo.images, 1, &err);
        if (!match)
            goto cleanup;
    }
    App app = {
        .cfg = cfg,
        .store = store,
        .scheduler = sch,
        .static_root = static_root,
        .study_root = cfg->stimuli_dir[0] ? study_root : NULL,
        .started_at = now_ms(),
        .wire = wire,
        .access = access,
        .space = space,
        .match = match,
    };
    HttpSettings hs = {
        .cfg = cfg,
        .routes = api_routes,
        .app = &app,
        .store = store,
        .writer = writer,
        .deadlines = deadlines,
        .access = access,
        .admin_token = token,
    };
    d = http_start_on(&hs, listen_fd, &err);
    listen_fd = -1; /* the daemon's now */
    if (!d)
        goto cleanup;

    char *base = cfg->public_url_set ? xstrdup(cfg->public_url)
                                     : xasprintf("http://%s:%d", cfg->listen_address, port);
    printf("triad: experiment '%s', %d stimuli, database %s\n", cfg->name, cfg->n_stimuli,
           cfg->database);
    printf("listening on http://%s:%d\n", strchr(cfg->listen_address, ':') ? "[::1]" : cfg->listen_address, port);
    printf("participant link: %s/%s?workerId=EXAMPLE_WORKER&assignmentId=EXAMPLE_ASSIGNMENT"
           "&hitId=EXAMPLE_HIT&turkSubmitTo=https%%3A%%2F%%2Fworkersandbox.mturk.com%s%s\n", base,
           matching ? "match.html" : "", cfg->access.entry_key[0] ? "&key=" : "", cfg->access.entry_key);
    /* Prolific's study URL: Prolific fills in the three placeholders. */
    printf("prolific study URL: %s/%s?PROLIFIC_PID={{%%PROLIFIC_PID%%}}&STUDY_ID={{%%STUDY_ID%%}}"
           "&SESSION_ID={{%%SESSION_ID%%}}%s%s\n", base, matching ? "match.html" : "",
           cfg->access.entry_key[0] ? "&key=" : "", cfg->access.entry_key);
    if (cfg->study.kiosk)
        printf("lab kiosk: %s/ (no platform ids; a fresh participant after each session)\n", base);
    printf("perceptual editor: %s/editor.html\n", base);
    printf("admin dashboard: %s/admin.html (token from $%s)\n", base, cfg->admin_token_env);
    printf("admin API: curl -H \"Authorization: Bearer $%s\" %s/api/v1/admin/status\n",
           cfg->admin_token_env, base);
    fflush(stdout);
    free(base);

    int sig = 0;
    sigwait(&sigs, &sig);
    LOG(LOG_INFO, "signal %d: shutting down", sig);
    rc = 0;
cleanup:
    /* Queued participant calls are committed and answered first; a request
     * that still arrives runs synchronously in the writer's stead. */
    store_writer_stop(writer);
    http_stop(d);        /* no request runs after this */
    deadlines_stop(deadlines);
    store_writer_free(writer);
    scheduler_stop(sch); /* waits for a selector call in progress */
    match_app_free(match);
    space_view_release(match_view);
    space_live_free(space);
    store_close(store);  /* every answer was committed when acknowledged */
    if (lock_fd >= 0)
        close(lock_fd);
    if (listen_fd >= 0)
        close(listen_fd);
    selector_destroy(&sel);
    wire_images_free(wire);
    access_free(access);
    if (err)
        fprintf(stderr, "triad serve: %s\n", err);
    free(err);
    config_free(cfg);
    return rc;
}
