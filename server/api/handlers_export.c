/* handlers_export.c: the admin downloads (Bearer token checked by the
 * router): responses CSV and JSON, participants CSV, MTurk assignments CSV,
 * embedding CSV, imported triplets CSV, and the online database backup,
 * streamed from a snapshot taken with the sqlite3_backup API. */
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "backup.h"
#include "exports.h"
#include "handlers.h"
#include "log.h"
#include "store_embedding.h"
#include "util.h"

static const char *arg(Request *r, const char *name)
{
    return MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, name);
}

/* ?cleaned=1|0 (default 0 = raw, like responses.csv); -1 if malformed.
 * ?confirmed=1: cleaned, of reconciled-confirmed sessions only: 2. */
static int cleaned_arg(Request *r)
{
    const char *k = arg(r, "confirmed");
    if (k && (!strcmp(k, "1") || !strcmp(k, "true") || !strcmp(k, "yes")))
        return 2;
    if (k && strcmp(k, "0") && strcmp(k, "false") && strcmp(k, "no"))
        return -1;
    const char *c = arg(r, "cleaned");
    if (!c || !strcmp(c, "0") || !strcmp(c, "false") || !strcmp(c, "no"))
        return 0;
    if (!strcmp(c, "1") || !strcmp(c, "true") || !strcmp(c, "yes"))
        return 1;
    return -1;
}

/* A file name for downloads: triad-<experiment>-<what>.<ext>, with the
 * experiment name reduced to [A-Za-z0-9._-]. */
static void download_name(Request *r, const char *what, char out[160])
{
    char name[64];
    size_t k = 0;
    for (const char *p = r->app->cfg->name; *p && k < sizeof name - 1; p++) {
        char c = *p;
        int ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                 c == '.' || c == '_' || c == '-';
        name[k++] = ok ? c : '_';
    }
    name[k] = '\0';
    snprintf(out, 160, "triad-%s-%s", k ? name : "experiment", what);
}

static enum MHD_Result reply_body(Request *r, const char *type, char *body, size_t len,
                                  const char *what)
{
    char fname[160];
    download_name(r, what, fname);
    enum MHD_Result ret = http_reply_bytes(r, MHD_HTTP_OK, type, body, len, fname);
    free(body);
    return ret;
}

enum MHD_Result handle_admin_export_responses(Request *r)
{
    int cleaned = cleaned_arg(r);
    if (cleaned < 0)
        return http_reply_error(r, ERR_BAD_REQUEST, "cleaned and confirmed must be 1 or 0");
    char *body = NULL, *err = NULL;
    size_t len = 0;
    if (store_export_csv(r->app->store, cleaned, &body, &len, &err) < 0)
        return http_reply_internal(r, err);
    return reply_body(r, "text/csv; charset=utf-8", body, len,
                      cleaned == 2 ? "responses-confirmed.csv"
                      : cleaned    ? "responses-cleaned.csv" : "responses-raw.csv");
}

enum MHD_Result handle_export_responses_json(Request *r)
{
    int cleaned = cleaned_arg(r);
    if (cleaned < 0)
        return http_reply_error(r, ERR_BAD_REQUEST, "cleaned must be 1 or 0");
    char *body = NULL, *err = NULL;
    size_t len = 0;
    if (exports_responses_json(r->app->store, cleaned, &body, &len, &err) < 0)
        return http_reply_internal(r, err);
    return reply_body(r, "application/json", body, len,
                      cleaned ? "responses-cleaned.json" : "responses-raw.json");
}

enum MHD_Result handle_export_participants(Request *r)
{
    char *body = NULL, *err = NULL;
    size_t len = 0;
    if (exports_participants_csv(r->app->store, now_ms(), &body, &len, &err) < 0)
        return http_reply_internal(r, err);
    return reply_body(r, "text/csv; charset=utf-8", body, len, "participants.csv");
}

enum MHD_Result handle_export_assignments(Request *r)
{
    int mask = exports_reject_mask(arg(r, "reject"));
    if (mask < 0)
        return http_reply_error(r, ERR_BAD_REQUEST,
                                "reject must be a comma-separated list of validation, training, "
                                "or none");
    char *body = NULL, *err = NULL;
    size_t len = 0;
    if (exports_assignments_csv(r->app->store, now_ms(), mask, &body, &len, &err) < 0)
        return http_reply_internal(r, err);
    return reply_body(r, "text/csv; charset=utf-8", body, len, "assignments.csv");
}

enum MHD_Result handle_export_embedding(Request *r)
{
    const char *which = arg(r, "which");
    if (!which)
        which = "current";
    if (strcmp(which, "current") && strcmp(which, "final"))
        return http_reply_error(r, ERR_BAD_REQUEST, "which must be current or final");
    /* The fits the adaptive selector stored (store_embedding.h): current =
     * the newest, final = the one stored at convergence. */
    const Config *cfg = r->app->cfg;
    json_t *all = NULL;
    char *body = NULL, *err = NULL;
    size_t len = 0;
    if (store_embedding_json(r->app->store, &all, &err) < 0)
        return http_reply_internal(r, err);
    json_t *e = json_object_get(all, which);
    if (!json_is_object(e)) {
        json_decref(all);
        return http_reply_error(r, ERR_NOT_FOUND,
                                !strcmp(which, "final")
                                    ? "no final embedding yet: it is stored when the experiment "
                                      "converges"
                                    : "no embedding has been fitted yet: the first is fitted when "
                                      "batch 1 completes (adaptive selector)");
    }
    const char **ids = malloc((size_t)cfg->n_stimuli * sizeof *ids);
    if (!ids) {
        json_decref(all);
        return http_reply_error(r, ERR_INTERNAL, "out of memory");
    }
    for (int i = 0; i < cfg->n_stimuli; i++)
        ids[i] = cfg->stimuli[i].id;
    int rc = exports_embedding_csv(e, ids, cfg->n_stimuli, &body, &len, &err);
    free(ids);
    json_decref(all);
    if (rc < 0)
        return http_reply_internal(r, err);
    return reply_body(r, "text/csv; charset=utf-8", body, len,
                      !strcmp(which, "final") ? "embedding-final.csv" : "embedding-current.csv");
}

enum MHD_Result handle_export_imported(Request *r)
{
    char *body = NULL, *err = NULL;
    size_t len = 0;
    if (exports_imported_csv(r->app->store, &body, &len, &err) < 0)
        return http_reply_internal(r, err);
    return reply_body(r, "text/csv; charset=utf-8", body, len, "imported.csv");
}

/* Streams the file behind fd (owned: MHD closes it) of `size` bytes. */
static enum MHD_Result reply_fd(Request *r, int fd, uint64_t size, const char *type,
                                const char *fname)
{
    struct MHD_Response *resp = MHD_create_response_from_fd64(size, fd);
    if (!resp) {
        close(fd);
        return MHD_NO;
    }
    char disp[256];
    snprintf(disp, sizeof disp, "attachment; filename=\"%s\"", fname);
    MHD_add_response_header(resp, "Content-Type", type);
    MHD_add_response_header(resp, "Content-Disposition", disp);
    MHD_add_response_header(resp, "Cache-Control", "no-store");
    /* The same headers as http.c's replies. */
    MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(resp, "Referrer-Policy", "no-referrer");
    enum MHD_Result ret = MHD_queue_response(r->conn, MHD_HTTP_OK, resp);
    MHD_destroy_response(resp);
    return ret;
}

enum MHD_Result handle_export_backup(Request *r)
{
    char *err = NULL;
    const char *tmpdir = getenv("TMPDIR");
    char *path = xasprintf("%s/triad-backup-XXXXXX", tmpdir && *tmpdir ? tmpdir : "/tmp");
    if (!path)
        return http_reply_error(r, ERR_INTERNAL, "out of memory");
    int fd = mkstemp(path);
    if (fd < 0) {
        err = xasprintf("backup: cannot create a temporary file in %s", path);
        free(path);
        return http_reply_internal(r, err);
    }
    close(fd);
    if (backup_to_file(r->app->cfg->database, path, &err) < 0) {
        unlink(path);
        free(path);
        return http_reply_internal(r, err);
    }
    /* Open, then unlink: the snapshot lives until MHD closes the descriptor. */
    fd = open(path, O_RDONLY);
    unlink(path);
    free(path);
    struct stat sb;
    if (fd < 0 || fstat(fd, &sb) != 0) {
        if (fd >= 0)
            close(fd);
        return http_reply_error(r, ERR_INTERNAL, "backup: cannot reopen the snapshot");
    }
    char fname[160], stamp[32], what[64];
    format_iso_ms(now_ms(), stamp);
    for (char *p = stamp; *p; p++)
        if (*p == ':')
            *p = '-';
    snprintf(what, sizeof what, "%s.db", stamp);
    download_name(r, what, fname);
    LOG(LOG_INFO, "backup download: %lld bytes", (long long)sb.st_size);
    return reply_fd(r, fd, (uint64_t)sb.st_size, "application/vnd.sqlite3", fname);
}
