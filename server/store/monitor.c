/* monitor.c: status with progress and ETA, the convergence series, and
 * participants with reasons, layered on the store's admin views. */
#include "monitor.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "log.h"
#include "store_embedding.h"
#include "util.h"
#include "store_internal.h"

int64_t monitor_parse_iso_ms(const char *s)
{
    int y, mo, d, h, mi, sec, ms = 0, n = 0;
    if (!s || sscanf(s, "%4d-%2d-%2dT%2d:%2d:%2d%n", &y, &mo, &d, &h, &mi, &sec, &n) != 6)
        return -1;
    const char *p = s + n;
    if (*p == '.') {
        int digits = 0;
        for (p++; *p >= '0' && *p <= '9'; p++, digits++)
            if (digits < 3)
                ms = 10 * ms + (*p - '0');
        for (; digits < 3; digits++)
            ms *= 10;
    }
    if (strcmp(p, "Z") || mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || sec > 60)
        return -1;
    /* Days from the civil date (H. Hinnant's algorithm), no timegm needed. */
    y -= mo <= 2;
    int era = (y >= 0 ? y : y - 399) / 400;
    int yoe = y - era * 400;
    int doy = (153 * (mo + (mo > 2 ? -3 : 9)) + 2) / 5 + d - 1;
    int doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    int64_t days = (int64_t)era * 146097 + doe - 719468;
    return ((days * 24 + h) * 60 + mi) * 60000 + (int64_t)sec * 1000 + ms;
}

char *monitor_reason(const char *outcome, int training_errors, int training_max_errors,
                     double consistency, double min_consistency, int timeout_s)
{
    if (!outcome)
        return xstrdup("");
    if (!strcmp(outcome, "rejected_training"))
        return xasprintf("%d training errors, more than the %d allowed", training_errors,
                         training_max_errors);
    if (!strcmp(outcome, "rejected_validation"))
        return isfinite(consistency)
                   ? xasprintf("validation consistency %.2f below the minimum %.2f", consistency,
                               min_consistency)
                   : xasprintf("validation consistency below the minimum %.2f", min_consistency);
    if (!strcmp(outcome, "abandoned"))
        return xasprintf("no answer for %d s (assignment_timeout_s); its triplets went back",
                         timeout_s);
    return xstrdup("");
}

/* The fair rule's reason for a rejection (or a flag), malloc'd; NULL when
 * monitor_reason's applies. */
static char *monitor_screen_reason(const json_t *scr)
{
    const char *rule = json_string_value(json_object_get(scr, "rule"));
    const char *by = json_string_value(json_object_get(scr, "decided_by"));
    if (!rule || strcmp(rule, "fair") || !by)
        return NULL;
    int flagged = json_is_true(json_object_get(scr, "flagged"));
    double stat = json_number_value(json_object_get(scr, "statistic"));
    double thr = json_number_value(json_object_get(scr, "threshold"));
    if (!strcmp(by, "repeats") && stat < thr)
        return xasprintf("%.0f of %lld repeats consistent, fewer than the %.0f an honest worker "
                         "gives on them (fair rule)", stat,
                         (long long)json_integer_value(json_object_get(scr, "repeats")), thr);
    if (!strcmp(by, "positions") && stat >= thr)
        return xasprintf("picked the same two positions in %.0f of %lld trials, %.0f or more is "
                         "clicking places, not pictures (fair rule)", stat,
                         (long long)json_integer_value(json_object_get(scr, "positions")), thr);
    if (!strcmp(by, "agreement") && stat < thr)
        return xasprintf("%sanswers agree with the %s no better than chance: z %.2f below %.2f "
                         "(fair rule)", flagged ? "flagged and accepted: " : "",
                         json_string_value(json_object_get(scr, "agreement_basis")), stat, thr);
    return NULL;
}

/* Accepted test responses of sessions accepted since `since` (ms), the
 * number of imported triplets, and when the first session started (ms; -1
 * if none). */
static int recent_accepted(Store *s, int64_t since, int64_t *n, int64_t *imported,
                           int64_t *first, char **errmsg)
{
    sqlite3_stmt *q = NULL;
    int rc = -1;
    pthread_mutex_lock(&s->mu);
    if (sqlite3_prepare_v2(s->db,
                           "SELECT (SELECT count(*) FROM trials t JOIN sessions s"
                           " ON s.id = t.session WHERE t.kind = 'test' AND s.outcome = 'accepted'"
                           " AND s.finished_at >= ?1), (SELECT count(*) FROM imported_triplets),"
                           " (SELECT min(created_at) FROM sessions)",
                           -1, &q, NULL) != SQLITE_OK) {
        store_db_err(s, "status rate", errmsg);
        goto cleanup;
    }
    sqlite3_bind_int64(q, 1, since);
    if (sqlite3_step(q) != SQLITE_ROW) {
        store_db_err(s, "status rate", errmsg);
        goto cleanup;
    }
    *n = sqlite3_column_int64(q, 0);
    *imported = sqlite3_column_int64(q, 1);
    *first = sqlite3_column_type(q, 2) == SQLITE_NULL ? -1 : sqlite3_column_int64(q, 2);
    rc = 0;
cleanup:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    return rc;
}

static json_int_t int_at(json_t *o, const char *key)
{
    return json_integer_value(json_object_get(o, key));
}

json_t *monitor_log_json(int max)
{
    LogEntry e[LOG_RING];
    long n_warn = 0, n_error = 0;
    if (max > LOG_RING)
        max = LOG_RING;
    int n = log_recent(e, max < 0 ? 0 : max, &n_warn, &n_error);
    json_t *recent = json_array();
    for (int k = 0; recent && k < n; k++) {
        char at[32];
        format_iso_ms(e[k].at_ms, at);
        json_array_append_new(recent, json_pack("{s:s, s:s, s:s}", "at", at, "level",
                                                e[k].level == LOG_ERROR ? "error" : "warn",
                                                "message", e[k].message));
    }
    return json_pack("{s:I, s:I, s:o}", "warnings", (json_int_t)n_warn, "errors",
                     (json_int_t)n_error, "recent", recent ? recent : json_array());
}

int monitor_status_json(Store *s, int64_t now, json_t **out, char **errmsg)
{
    const Config *cfg = s->cfg;
    json_t *st = NULL;
    int64_t recent = 0, imported = 0, first = -1;
    *out = NULL;
    if (store_status_json(s, now, &st, errmsg) < 0)
        return -1;
    if (recent_accepted(s, now - (int64_t)MONITOR_RATE_WINDOW_S * 1000, &recent, &imported,
                        &first, errmsg) < 0) {
        json_decref(st);
        return -1;
    }
    /* Collected = accepted responses that count toward batch completion (at
     * most responses_per_triplet per triplet); needed = all max_iterations
     * batches, an upper bound since the run may converge sooner. */
    const SamplingConfig *sc = &cfg->sampling;
    json_int_t collected = 0;
    json_t *b;
    size_t i;
    json_array_foreach(json_object_get(st, "batches"), i, b)
        collected += int_at(b, "responses_counted");
    json_int_t needed = (json_int_t)sc->max_iterations * sc->batch_size * sc->responses_per_triplet;
    json_t *cur = json_object_get(st, "batch");
    json_int_t bgot = json_is_object(cur) ? int_at(cur, "responses_counted") : 0;
    json_int_t bneed = json_is_object(cur) ? int_at(cur, "responses_needed") : 0;
    /* The rate over the window, or over the time since the first session
     * started when that is shorter (else the first hour of a study would
     * look up to 60 times slower than it is), but over at least
     * MONITOR_RATE_MIN_S so that the first minutes give no wild figures. */
    double window = MONITOR_RATE_WINDOW_S;
    if (first >= 0 && (double)(now - first) / 1000.0 < window)
        window = (double)(now - first) / 1000.0;
    if (window < MONITOR_RATE_MIN_S)
        window = MONITOR_RATE_MIN_S;
    double rate = (double)recent * 3600.0 / window; /* per hour */
    const char *state = json_string_value(json_object_get(json_object_get(st, "experiment"), "state"));
    int done = state && strcmp(state, "running");
    json_t *progress = json_pack(
        "{s:I, s:I, s:o, s:i, s:o, s:o}", "responses_collected", collected, "responses_needed",
        needed, "responses_per_hour", recent > 0 ? json_real(rate) : json_null(), "window_s",
        (int)ceil(window), "eta_s",
        done ? json_integer(0)
        : recent > 0 ? json_integer((json_int_t)ceil((double)(needed > collected ? needed - collected : 0) / rate * 3600.0))
                     : json_null(),
        "batch_eta_s",
        done || !json_is_object(cur) ? json_null()
        : recent > 0 ? json_integer((json_int_t)ceil((double)(bneed > bgot ? bneed - bgot : 0) / rate * 3600.0))
                     : json_null());
    json_t *people = json_object_get(st, "participants");
    json_object_set_new(people, "in_progress",
                        json_integer(int_at(people, "training") + int_at(people, "experiment")));
    json_t *sampling = json_pack("{s:i, s:i, s:i, s:f, s:s}", "batch_size", sc->batch_size,
                                 "responses_per_triplet", sc->responses_per_triplet,
                                 "max_iterations", sc->max_iterations, "min_mean_info_gain",
                                 sc->min_mean_info_gain, "selector", sc->selector);
    json_t *stimuli = json_array();
    for (int k = 0; stimuli && k < cfg->n_stimuli; k++) {
        char *url = xasprintf("/%s", cfg->stimuli[k].image);
        json_array_append_new(stimuli, json_pack("{s:s, s:s}", "id", cfg->stimuli[k].id,
                                                 "image", url ? url : ""));
        free(url);
    }
    if (!progress || !sampling || !stimuli) {
        json_decref(progress);
        json_decref(sampling);
        json_decref(stimuli);
        json_decref(st);
        set_err(errmsg, "status: out of memory");
        return -1;
    }
    json_object_set_new(st, "progress", progress);
    json_object_set_new(st, "sampling", sampling);
    json_object_set_new(st, "stimuli", stimuli);
    json_object_set_new(st, "imported_triplets", json_integer((json_int_t)imported));
    json_t *lg = monitor_log_json(MONITOR_LOG_RECENT);
    json_object_set_new(st, "server_log", lg ? lg : json_null());
    *out = st;
    return 0;
}

/* metrics[key] as a JSON real, or JSON null when it is not a number. */
static json_t *metric(json_t *metrics, const char *key)
{
    json_t *v = json_object_get(metrics, key);
    return json_is_number(v) ? json_real(json_number_value(v)) : json_null();
}

/* A stored error curve as fractions, like every other error in the
 * convergence reply: curves stored before cv.h switched to fractions say
 * "percent ..." in their error_unit and are divided by 100. */
static json_t *fractions(json_t *curve, const char *unit)
{
    double div = unit && !strncmp(unit, "percent", 7) ? 100.0 : 1.0;
    json_t *out = json_array(), *v;
    size_t i;
    json_array_foreach(curve, i, v)
        json_array_append_new(out, json_is_number(v) ? json_real(json_number_value(v) / div)
                                                     : json_null());
    return out;
}

/* The λ cross-validation curve stored with the final fit (metrics.cv, see
 * selector_adaptive.c), in the dashboard's shape; NULL when there is none. */
static json_t *lambda_curve(json_t *fit)
{
    json_t *cv = json_object_get(json_object_get(fit, "metrics"), "cv");
    if (!json_is_object(cv) || !json_is_array(json_object_get(cv, "lambda")))
        return NULL;
    const char *unit = json_string_value(json_object_get(cv, "error_unit"));
    return json_pack("{s:O, s:o, s:o, s:o, s:o, s:O?, s:O?, s:O?, s:O?, s:O?, s:O?, s:O?, s:O?, "
                     "s:O?, s:O?, s:O?}",
                     "lambda", json_object_get(cv, "lambda"), "training_error_mean",
                     fractions(json_object_get(cv, "training_error_mean"), unit),
                     "training_error_sd",
                     fractions(json_object_get(cv, "training_error_sd"), unit),
                     "validation_error_mean",
                     fractions(json_object_get(cv, "validation_error_mean"), unit),
                     "validation_error_sd",
                     fractions(json_object_get(cv, "validation_error_sd"), unit), "uncertified",
                     json_object_get(cv, "uncertified"), "rule", json_object_get(cv, "rule"),
                     "argmin_lambda", json_object_get(cv, "argmin_lambda"), "at_grid_edge",
                     json_object_get(cv, "at_grid_edge"), "rank_mean",
                     json_object_get(cv, "rank_mean"), "best_lambda",
                     json_object_get(cv, "best_lambda"), "lambda_configured",
                     json_object_get(cv, "lambda_configured"), "repeats",
                     json_object_get(cv, "repeats"), "unsolved", json_object_get(cv, "unsolved"),
                     "seconds", json_object_get(cv, "seconds"), "responses",
                     json_object_get(fit, "responses"));
}

/* [[t, n]]: after each accepted session (t = its finish, seconds since the
 * epoch), the accepted test responses so far: the collection curve. */
static int accepted_timeline(Store *s, json_t **out, char **errmsg)
{
    sqlite3_stmt *q = NULL;
    json_t *list = json_array();
    json_int_t cum = 0;
    int rc = -1, step;
    pthread_mutex_lock(&s->mu);
    if (!list || sqlite3_prepare_v2(s->db,
                                    "SELECT s.finished_at, count(t.id) FROM sessions s"
                                    " JOIN trials t ON t.session = s.id AND t.kind = 'test'"
                                    " WHERE s.outcome = 'accepted' GROUP BY s.id"
                                    " ORDER BY s.finished_at, s.id",
                                    -1, &q, NULL) != SQLITE_OK) {
        store_db_err(s, "timeline", errmsg);
        goto cleanup;
    }
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        cum += sqlite3_column_int64(q, 1);
        json_array_append_new(list, json_pack("[f, I]", sqlite3_column_int64(q, 0) / 1000.0, cum));
    }
    if (step != SQLITE_DONE) {
        store_db_err(s, "timeline", errmsg);
        goto cleanup;
    }
    *out = list;
    list = NULL;
    rc = 0;
cleanup:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    json_decref(list);
    return rc;
}

int monitor_convergence_json(Store *s, json_t **out, char **errmsg)
{
    json_t *st = NULL, *fits = NULL, *series = json_array(), *lambda_cv = NULL, *timeline = NULL;
    json_t *b, *f;
    size_t i;
    json_int_t cum = 0;
    int rc = -1;
    *out = NULL;
    if (!series || store_status_json(s, 0, &st, errmsg) < 0 ||
        store_fits_json(s, &fits, errmsg) < 0 || accepted_timeline(s, &timeline, errmsg) < 0)
        goto cleanup;
    json_t *batches = json_object_get(st, "batches"), *flist = json_object_get(fits, "fits");
    json_array_foreach(batches, i, b)
    {
        json_int_t idx = int_at(b, "index");
        /* The refit on everything accepted when this batch completed: the
         * 'batch' fit that chose the next batch, or the final fit (which
         * wins if both exist). */
        json_t *fit = NULL;
        size_t k;
        json_array_foreach(flist, k, f)
        {
            const char *kind = json_string_value(json_object_get(f, "kind"));
            json_int_t fb = int_at(f, "batch");
            int is_final = kind && !strcmp(kind, "final");
            if ((is_final && fb == idx) || (!is_final && fb == idx + 1 && !fit))
                fit = f;
        }
        json_t *fm = json_object_get(fit, "metrics");
        cum += int_at(b, "responses_accepted");
        json_t *row = json_pack(
            "{s:I, s:O, s:O, s:I, s:I, s:o, s:s?, s:o, s:o, s:o, s:o, s:o, s:o}", "batch", idx,
            "state", json_object_get(b, "state"), "selector", json_object_get(b, "selector"),
            "responses_accepted", int_at(b, "responses_accepted"), "responses_accepted_cumulative",
            cum, "mean_ig", metric(json_object_get(b, "metrics"), "mean_info_gain"), "fit",
            fit ? json_string_value(json_object_get(fit, "kind")) : NULL, "responses_fitted",
            fit ? json_integer(int_at(fit, "responses")) : json_null(), "lambda",
            fit ? json_real(json_number_value(json_object_get(fit, "lambda"))) : json_null(),
            "dims", fit ? json_integer(int_at(fit, "dims")) : json_null(), "training_error",
            metric(fm, "training_error"), "cv_error", metric(fm, "cv_error"), "cv_error_sd",
            metric(fm, "cv_error_sd"));
        if (!row || json_array_append_new(series, row) < 0)
            goto oom;
        json_t *fb = json_object_get(b, "fallback");
        json_object_set_new(row, "fallback", fb ? json_incref(fb) : json_null());
        json_t *curve = fit ? lambda_curve(fit) : NULL;
        if (curve) {
            json_decref(lambda_cv);
            lambda_cv = curve;
        }
    }
    *out = json_pack("{s:o, s:o, s:o}", "series", series, "lambda_cv",
                     lambda_cv ? lambda_cv : json_null(), "timeline", timeline);
    series = lambda_cv = timeline = NULL;
    if (!*out)
        goto oom;
    rc = 0;
    goto cleanup;
oom:
    set_err(errmsg, "convergence: out of memory");
cleanup:
    json_decref(st);
    json_decref(fits);
    json_decref(series);
    json_decref(lambda_cv);
    json_decref(timeline);
    return rc;
}

int monitor_participants_json(Store *s, int64_t now, json_t **out, char **errmsg)
{
    const Config *cfg = s->cfg;
    json_t *p;
    size_t i;
    if (store_participants_json(s, out, errmsg) < 0)
        return -1;
    json_array_foreach(json_object_get(*out, "participants"), i, p)
    {
        json_t *vc = json_object_get(p, "validation_consistency");
        char *reason = monitor_reason(json_string_value(json_object_get(p, "outcome")),
                                      (int)int_at(p, "training_errors"),
                                      cfg->protocol.training_max_errors,
                                      json_is_number(vc) ? json_number_value(vc) : NAN,
                                      cfg->protocol.validation_min_consistency,
                                      cfg->protocol.assignment_timeout_s);
        json_t *scr = json_object_get(p, "screening");
        if (json_is_object(scr)) { /* what decided, flat for the CSV */
            json_object_set(p, "screening_rule", json_object_get(scr, "rule"));
            json_object_set(p, "decided_by", json_object_get(scr, "decided_by"));
            json_object_set(p, "statistic", json_object_get(scr, "statistic"));
            json_object_set(p, "threshold", json_object_get(scr, "threshold"));
            json_object_set_new(p, "flagged", json_boolean(json_is_true(json_object_get(scr, "flagged"))));
            char *fair = monitor_screen_reason(scr);
            if (fair) {
                free(reason);
                reason = fair;
            }
        }
        json_object_set_new(p, "reason", json_string(reason ? reason : ""));
        free(reason);
        int64_t t0 = monitor_parse_iso_ms(json_string_value(json_object_get(p, "started_at")));
        int64_t t1 = monitor_parse_iso_ms(json_string_value(json_object_get(p, "finished_at")));
        if (t1 < 0)
            t1 = json_is_string(json_object_get(p, "outcome")) ? -1 : now;
        if (t1 < 0) /* abandoned: time to the last activity */
            t1 = monitor_parse_iso_ms(json_string_value(json_object_get(p, "last_active_at")));
        json_object_set_new(p, "duration_s",
                            t0 >= 0 && t1 >= t0 ? json_real((double)(t1 - t0) / 1000.0)
                                                : json_null());
    }
    return 0;
}
